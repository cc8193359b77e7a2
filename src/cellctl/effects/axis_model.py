"""The frozen model of one axis and its TOML file form (plant-model.md, "Model file").

The model stands for the equations

    inertia · q̈ = τ_act − Σ effect terms(q, q̇)
    τ_act = saturation(gain · deadzone(u(t − delay)), q̇)
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from numpy.typing import ArrayLike

from cellctl.effects.actuator import Deadzone, Delay, TorqueSaturation
from cellctl.effects.effect import (
    Effect,
    FloatOrArray,
    as_float_array,
    effect_from_dict,
    zeros_like_broadcast,
)
from cellctl.errors import ConfigError

_STRING_FIELDS = ("name", "input", "coordinate")
_NUMBER_FIELDS = ("inertia", "gain")
_FIELDS = (*_STRING_FIELDS, *_NUMBER_FIELDS, "effect")


@dataclasses.dataclass(frozen=True)
class AxisModel:
    """One axis: its data columns, inertia, input gain and effects, in the units of plant-model.md.

    Units: q in [rad] (rotary) or [m] (linear); torques in [N·m] or [N].
    """

    name: str  # free text
    input: str  # the run's column holding the input u
    coordinate: str  # the run's column holding the measured position q
    inertia: float  # [kg·m²] (rotary) or [kg] (linear), > 0
    gain: float  # torque (force) per unit of input: [N·m/unit] or [N/unit]
    effects: tuple[Effect, ...] = ()

    def __post_init__(self) -> None:
        where = f"axis model {self.name!r}"
        object.__setattr__(self, "effects", tuple(self.effects))
        object.__setattr__(self, "inertia", float(self.inertia))
        object.__setattr__(self, "gain", float(self.gain))
        if not (math.isfinite(self.inertia) and self.inertia > 0.0):
            raise ConfigError(
                f"{where}: field 'inertia' must be finite and > 0, got {self.inertia}"
            )
        if not math.isfinite(self.gain):
            raise ConfigError(f"{where}: field 'gain' must be finite, got {self.gain}")
        if self.input == self.coordinate or "t" in (self.input, self.coordinate):
            raise ConfigError(
                f"{where}: fields 'input' ({self.input!r}) and 'coordinate' "
                f"({self.coordinate!r}) must name two different columns, neither the time 't'"
            )
        for i, e in enumerate(self.effects):
            if not isinstance(e, Effect):
                raise ConfigError(f"{where}: effects[{i}] is not an Effect: {e!r}")

    # ---- the effects by role -------------------------------------------------------------

    @functools.cached_property
    def friction_effects(self) -> tuple[Effect, ...]:
        """The dissipative force terms."""
        return tuple(e for e in self.effects if e.is_friction)

    @functools.cached_property
    def conservative_effects(self) -> tuple[Effect, ...]:
        """The conservative force terms (gravity)."""
        return tuple(e for e in self.effects if e.is_conservative)

    @functools.cached_property
    def deadzones(self) -> tuple[Deadzone, ...]:
        """The input deadzones, applied in file order."""
        return tuple(e for e in self.effects if isinstance(e, Deadzone))

    @functools.cached_property
    def saturations(self) -> tuple[TorqueSaturation, ...]:
        """The actuator limits, applied in file order."""
        return tuple(e for e in self.effects if isinstance(e, TorqueSaturation))

    @property
    def kinds(self) -> tuple[str, ...]:
        """The kind of every effect, in order."""
        return tuple(e.kind for e in self.effects)

    @property
    def delay_seconds(self) -> float:
        """Total input delay [s] (delays add)."""
        return sum((e.seconds for e in self.effects if isinstance(e, Delay)), 0.0)

    # ---- the terms of the equation --------------------------------------------------------

    def friction_torque(self, q: ArrayLike, v: ArrayLike) -> FloatOrArray:
        """Σ dissipative terms [N·m] at (q, v), the broadcast shape of q and v."""
        total = zeros_like_broadcast(q, v)
        for e in self.friction_effects:
            total = total + e.torque(q, v)
        return total

    def conservative_torque(self, q: ArrayLike) -> FloatOrArray:
        """Σ conservative terms [N·m] at q, the shape of q."""
        total = zeros_like_broadcast(q)
        for e in self.conservative_effects:
            total = total + e.torque(q, 0.0)
        return total

    def force_torque(self, q: ArrayLike, v: ArrayLike) -> FloatOrArray:
        """Σ every force term [N·m]: friction plus conservative."""
        return self.friction_torque(q, v) + self.conservative_torque(q)

    def breakaway(self, q: ArrayLike, direction: ArrayLike) -> FloatOrArray:
        """Total static friction magnitude [N·m] at rest for a push in `direction` (±1)."""
        total = zeros_like_broadcast(q, direction)
        for e in self.friction_effects:
            total = total + e.breakaway(q, direction)
        return total

    def at_rest_friction(self, q: ArrayLike, direction: ArrayLike) -> FloatOrArray:
        """Σ dissipative terms [N·m] at v → 0⁺ in `direction` (±1), once broken away."""
        total = zeros_like_broadcast(q, direction)
        for e in self.friction_effects:
            total = total + e.at_rest_torque(q, direction)
        return total

    def input_transform(self, u: ArrayLike) -> FloatOrArray:
        """The (already delayed) input after the deadzones, in the input's unit."""
        out: FloatOrArray = as_float_array(u)
        for dz in self.deadzones:
            out = dz.apply(out)
        return out

    def actuator_torque(self, u_delayed: ArrayLike, v: ArrayLike) -> FloatOrArray:
        """τ_act [N·m] = saturation(gain · deadzone(u_delayed), v); broadcast of u and v."""
        tau = self.gain * self.input_transform(u_delayed)
        for sat in self.saturations:
            tau = sat.limit(tau, v)
        return tau

    # ---- building corrected models --------------------------------------------------------

    def replace(self, **changes: Any) -> AxisModel:
        """A copy with some fields changed (validated like a new model)."""
        return dataclasses.replace(self, **changes)

    def with_effects(self, effects: Iterable[Effect]) -> AxisModel:
        """A copy with `effects` in place of this model's effects."""
        return self.replace(effects=tuple(effects))

    def without(self, *kinds: str) -> AxisModel:
        """A copy with every effect of the given kinds removed."""
        return self.with_effects(e for e in self.effects if e.kind not in kinds)

    # ---- the file form --------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The model as the TOML document's table (`effect` is the array of effect tables)."""
        return {
            "name": self.name,
            "input": self.input,
            "coordinate": self.coordinate,
            "inertia": self.inertia,
            "gain": self.gain,
            "effect": [e.to_dict() for e in self.effects],
        }

    def dumps(self) -> str:
        """The model file text; `loads_axis_model(m.dumps()) == m` exactly."""
        lines = [f"{key} = {_toml_str(getattr(self, key))}" for key in _STRING_FIELDS]
        lines += [f"{key} = {_toml_float(getattr(self, key))}" for key in _NUMBER_FIELDS]
        for e in self.effects:
            lines += ["", "[[effect]]", f"kind = {_toml_str(e.kind)}"]
            lines += [f"{key} = {_toml_float(value)}" for key, value in e.params().items()]
        return "\n".join(lines) + "\n"

    def save(self, path: str | Path) -> None:
        """Write the model file to `path` (UTF-8)."""
        Path(path).write_text(self.dumps(), encoding="utf-8")


def _toml_float(x: float) -> str:
    """The shortest TOML float literal that reads back as exactly x (x finite)."""
    return repr(float(x))


def _toml_str(s: str) -> str:
    """A TOML basic string for s, escaping quotes, backslashes and control characters."""
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def axis_model_from_dict(doc: Mapping[str, Any], where: str) -> AxisModel:
    """The model described by a parsed model document; errors are prefixed by `where`."""
    unknown = sorted(set(doc) - set(_FIELDS))
    if unknown:
        raise ConfigError(
            f"{where}: unknown field {unknown[0]!r} (valid fields: {', '.join(_FIELDS)})"
        )
    values: dict[str, Any] = {}
    for key in _STRING_FIELDS:
        if key not in doc:
            raise ConfigError(f"{where}: missing field {key!r}")
        if not isinstance(doc[key], str):
            raise ConfigError(f"{where}: field {key!r} must be a string, got {doc[key]!r}")
        values[key] = doc[key]
    for key in _NUMBER_FIELDS:
        if key not in doc:
            raise ConfigError(f"{where}: missing field {key!r}")
        value = doc[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(
                f"{where}: field {key!r} must be a number, got {value!r} ({type(value).__name__})"
            )
        values[key] = float(value)
    if not (math.isfinite(values["inertia"]) and values["inertia"] > 0.0):
        raise ConfigError(f"{where}: field 'inertia' must be finite and > 0, got {doc['inertia']}")
    if not math.isfinite(values["gain"]):
        raise ConfigError(f"{where}: field 'gain' must be finite, got {doc['gain']}")
    tables = doc.get("effect", [])
    if not isinstance(tables, list):
        raise ConfigError(f"{where}: field 'effect' must be an array of tables ([[effect]])")
    effects = tuple(effect_from_dict(t, f"{where}: effect[{i}]") for i, t in enumerate(tables))
    return AxisModel(**values, effects=effects)


def loads_axis_model(text: str, where: str = "<string>") -> AxisModel:
    """The model in a TOML text; `where` (a file name) prefixes every error message."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: not valid TOML: {exc}") from exc
    return axis_model_from_dict(doc, where)


def load_axis_model(path: str | Path) -> AxisModel:
    """The model in the TOML file at `path`; errors name the file and the field."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the model file: {exc}") from exc
    return loads_axis_model(text, str(path))
