"""The LPS drawing cell file's schema (cells/lps-drawing.toml) → `LpsDrawingSetup`.

Every table is optional and every key in it too; a missing one takes the default of the
dataclass it fills (`cellctl.study.lps_drawing`, `lps_drawing_world`). Unknown tables or keys,
wrong types and out-of-range values raise `ConfigError` naming the table, the key and the valid
choices. Units are in the key names where they are not SI (`_mm`, `_deg`).

    [cell]           study = "lps-drawing" (what `cellctl run` dispatches on; only this value),
                     name, task (relative to the cell file), robot, start_s, settle_s, duration_s
    [world]          X_BW, X_BS, X_RP as { xyz_mm = [x, y, z], rpy_deg = [r, p, y] }
    [miscalibration] d1_mm, a2_mm, a3_mm, d5_mm, joint_offset_deg = [5 angles]
    [plotter]        motion = { kind, speed, extent, heading_deg, turn_rate, turn_amplitude_deg,
                     seed }
    [robot]          rate_hz, bandwidth_hz, damping, friction, friction_feedforward
    [lps]            rate_hz, latency_s, noise_mm, seed (the palette's reflectors: seed + 1)
    [force_sensor]   rate_hz, latency_s, noise_n, bias_n, seed
    [contact]        stiffness, damping, friction, slip_velocity
    [servo]          `HybridServoSpec` fields; dither_hz = [2]; singular_region, damping_max
    [estimator]      kind, stride, window, correction_window, ridge, forgetting, gain
    [exploration]    duration_s, amplitude_deg = [5], frequency_hz = [5], ramp_s
    [guard]          max_force_n, max_innovation_mm, max_path_error_mm, lift_mm, lift_speed_mm_s
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from cellctl.control.arm_loop import ArmLoopConfig
from cellctl.control.sensor_hybrid import HybridServoSpec
from cellctl.control.sensor_servo import DlsSpec
from cellctl.errors import ConfigError
from cellctl.geometry import Array, rotation_from_rpy, transform
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.sensors.contact import ContactSpec
from cellctl.sensors.force import ForceSensorSpec
from cellctl.sensors.lps import LpsSpec
from cellctl.sensors.tip_lps import TipLpsSpec
from cellctl.study.lps_drawing import EstimatorSpec, Exploration, LpsDrawingSetup
from cellctl.study.lps_drawing_guard import GuardSpec
from cellctl.study.lps_drawing_truth import Miscalibration
from cellctl.study.lps_drawing_world import WorldSpec

STUDY = "lps-drawing"  # [cell] study: the one value this schema accepts

TABLES = (
    "cell",
    "world",
    "miscalibration",
    "plotter",
    "robot",
    "lps",
    "force_sensor",
    "contact",
    "servo",
    "estimator",
    "exploration",
    "guard",
)


class _Table:
    """One table of the file: typed reads, and a check that nothing unknown is left."""

    def __init__(self, source: str, data: Mapping[str, Any], name: str) -> None:
        value = data.get(name, {})
        if not isinstance(value, Mapping):
            raise ConfigError(f"{source}: [{name}] must be a table")
        self.source, self.name, self.table = source, name, value

    def fail(self, key: str, why: str) -> ConfigError:
        return ConfigError(f"{self.source}: [{self.name}] {key}: {why}")

    def only(self, keys: tuple[str, ...] | list[str]) -> None:
        unknown = sorted(set(self.table) - set(keys))
        if unknown:
            raise self.fail(", ".join(unknown), f"unknown key; valid: {', '.join(sorted(keys))}")

    def number(
        self,
        key: str,
        default: float,
        scale: float = 1.0,
        *,
        within: tuple[float, float] | None = None,
        above: float | None = None,
    ) -> float:
        """The value × scale, or `default` (already SI) when the key is absent. `within` [lo, hi]
        and `above` (> it) bound the value as written in the file (the key's own unit)."""
        value = self.table.get(key, None)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"expected a number, got {value!r}")
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value!r}")
        if within is not None and not within[0] <= value <= within[1]:
            raise self.fail(key, f"must be within [{within[0]:g}, {within[1]:g}], got {value:g}")
        if above is not None and not value > above:
            raise self.fail(key, f"must be > {above:g}, got {value:g}")
        return float(value) * scale

    def integer(self, key: str, default: int, *, least: int | None = None) -> int:
        value = self.table.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"expected an integer, got {value!r}")
        if least is not None and value < least:
            raise self.fail(key, f"must be ≥ {least}, got {value}")
        return value

    def flag(self, key: str, default: bool) -> bool:
        value = self.table.get(key, default)
        if not isinstance(value, bool):
            raise self.fail(key, f"expected true or false, got {value!r}")
        return value

    def text(self, key: str, default: str) -> str:
        value = self.table.get(key, default)
        if not isinstance(value, str):
            raise self.fail(key, f"expected a string, got {value!r}")
        return value

    def numbers(
        self,
        key: str,
        default: tuple[float, ...],
        scale: float = 1.0,
        *,
        within: tuple[float, float] | None = None,
    ) -> tuple[float, ...]:
        """As `number`, for a list as long as `default`; `within` bounds each entry."""
        value = self.table.get(key, None)
        if value is None:
            return default
        if (
            not isinstance(value, list)
            or len(value) != len(default)
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
            or not all(math.isfinite(v) for v in value)
        ):
            raise self.fail(key, f"expected a list of {len(default)} numbers, got {value!r}")
        if within is not None and not all(within[0] <= v <= within[1] for v in value):
            raise self.fail(
                key, f"every entry must be within [{within[0]:g}, {within[1]:g}], got {value}"
            )
        return tuple(float(v) * scale for v in value)

    def frame(self, key: str, default: Array) -> Array:
        value = self.table.get(key, None)
        if value is None:
            return default
        if not isinstance(value, Mapping):
            raise self.fail(key, "a frame is a table { xyz_mm = [x, y, z], rpy_deg = [r, p, y] }")
        sub = _Table(self.source, {key: value}, key)
        sub.name = f"{self.name}.{key}"
        sub.only(("xyz_mm", "rpy_deg"))
        xyz = sub.numbers("xyz_mm", (0.0, 0.0, 0.0), 1e-3)
        rpy = sub.numbers("rpy_deg", (0.0, 0.0, 0.0), math.pi / 180.0)
        return transform(rotation_from_rpy(*rpy), xyz)


def _dataclass_keys(cls: type) -> list[str]:
    return [f.name for f in fields(cls)]


def parse_lps_drawing(
    data: Mapping[str, Any], *, source: str = "<lps-drawing>", base_dir: Path | None = None
) -> LpsDrawingSetup:
    """The setup a parsed cell file describes; `base_dir` resolves the task's relative path."""
    unknown = sorted(set(data) - set(TABLES))
    if unknown:
        raise ConfigError(f"{source}: unknown table(s) {unknown}; valid: {', '.join(TABLES)}")
    base = LpsDrawingSetup()
    try:
        return _parse(data, source, base_dir, base)
    except (ValueError, TypeError) as exc:  # a dataclass's own check, not yet a ConfigError
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{source}: {exc}") from exc


def _parse(
    data: Mapping[str, Any], source: str, base_dir: Path | None, base: LpsDrawingSetup
) -> LpsDrawingSetup:
    cell = _Table(source, data, "cell")
    cell.only(("study", "name", "task", "robot", "start_s", "settle_s", "duration_s"))
    study = cell.text("study", STUDY)  # absent: fine for the module command, which needs no key
    if study != STUDY:
        raise cell.fail("study", f"{study!r}; valid: {STUDY!r} (this file's schema)")
    task = cell.text("task", base.task)  # absent: the seed ellipse in the repository's cells/
    if base_dir is not None and not Path(task).is_absolute():
        task = str(base_dir / task)
    duration = cell.number("duration_s", math.nan, above=0.0)

    world = _Table(source, data, "world")
    world.only(("X_BW", "X_BS", "X_RP"))
    w0 = base.world

    mis = _Table(source, data, "miscalibration")
    mis.only(("d1_mm", "a2_mm", "a3_mm", "d5_mm", "joint_offset_deg"))
    m0 = w0.miscalibration
    miscalibration = Miscalibration(
        d1=mis.number("d1_mm", m0.d1, 1e-3, within=(-50.0, 50.0)),
        a2=mis.number("a2_mm", m0.a2, 1e-3, within=(-50.0, 50.0)),
        a3=mis.number("a3_mm", m0.a3, 1e-3, within=(-50.0, 50.0)),
        d5=mis.number("d5_mm", m0.d5, 1e-3, within=(-50.0, 50.0)),
        joint_offset=mis.numbers(
            "joint_offset_deg", m0.joint_offset, math.pi / 180.0, within=(-5.0, 5.0)
        ),
    )

    plotter = _Table(source, data, "plotter")
    plotter.only(("motion",))
    motion = _motion(source, plotter.table.get("motion", {}), w0.motion)

    robot = _Table(source, data, "robot")
    robot.only(("rate_hz", "bandwidth_hz", "damping", "friction", "friction_feedforward"))
    l0 = w0.loop
    loop = ArmLoopConfig(
        rate_hz=robot.number("rate_hz", l0.rate_hz, within=(100.0, 10_000.0)),
        bandwidth_hz=robot.number("bandwidth_hz", l0.bandwidth_hz, within=(0.5, 100.0)),
        damping=robot.number("damping", l0.damping, above=0.0),
        friction=robot.flag("friction", l0.friction),
        friction_feedforward=robot.flag("friction_feedforward", l0.friction_feedforward),
    )

    lps = _Table(source, data, "lps")
    lps.only(("rate_hz", "latency_s", "noise_mm", "seed"))
    t0 = w0.tip_lps
    # The world keeps 0.2 s of encoder history to pair each LPS sample with the joints at its
    # stamp, and sizes its force buffer from the latency: 0.15 s leaves room for both.
    rate = lps.number("rate_hz", t0.rate_hz, within=(10.0, 1000.0))
    latency = lps.number("latency_s", t0.latency_s, within=(0.0, 0.15))
    noise = lps.number("noise_mm", t0.noise_m, 1e-3, within=(0.0, 100.0))
    seed = lps.integer("seed", t0.seed, least=0)
    tip_lps = TipLpsSpec(rate_hz=rate, latency_s=latency, noise_m=noise, seed=seed)
    palette_lps = LpsSpec(rate_hz=rate, latency_s=latency, noise_point_m=noise, seed=seed + 1)

    force = _Table(source, data, "force_sensor")
    force.only(_dataclass_keys(ForceSensorSpec))
    f0 = w0.force
    force_spec = ForceSensorSpec(
        rate_hz=force.number("rate_hz", f0.rate_hz, within=(10.0, 10_000.0)),
        latency_s=force.number("latency_s", f0.latency_s, within=(0.0, 0.15)),
        noise_n=force.number("noise_n", f0.noise_n, within=(0.0, 100.0)),
        bias_n=force.number("bias_n", f0.bias_n, within=(-100.0, 100.0)),
        seed=force.integer("seed", f0.seed, least=0),
    )

    contact = _Table(source, data, "contact")
    contact.only(_dataclass_keys(ContactSpec))
    c0 = w0.contact
    contact_spec = ContactSpec(
        stiffness=contact.number("stiffness", c0.stiffness, above=0.0),
        damping=contact.number("damping", c0.damping, within=(0.0, math.inf)),
        friction=contact.number("friction", c0.friction, within=(0.0, 2.0)),
        slip_velocity=contact.number("slip_velocity", c0.slip_velocity, above=0.0),
    )

    servo = _Table(source, data, "servo")
    s0 = base.servo
    scalar = [k for k in _dataclass_keys(HybridServoSpec) if k not in ("dither_hz", "dls")]
    dls_keys = ("damping_max", "singular_region", "limit_gain", "limit_activation", "limit_power")
    servo.only([*scalar, "dither_hz", *dls_keys])
    d0 = s0.dls
    # The dither is a sinusoid on the reference the outer loop sets at the LPS rate: at a
    # tenth of that rate or more it is sampled too coarsely to be one.
    pitch_hz, roll_hz = servo.numbers("dither_hz", s0.dither_hz, within=(0.0, rate / 10.0))
    dither = (pitch_hz, roll_hz)
    servo_spec = replace(
        s0,
        **{k: _servo_number(servo, k, getattr(s0, k)) for k in scalar},
        dither_hz=dither,
        dls=DlsSpec(
            damping=servo.number("damping_max", d0.damping),
            singular_region=servo.number("singular_region", d0.singular_region),
            limit_gain=servo.number("limit_gain", d0.limit_gain),
            limit_activation=servo.number("limit_activation", d0.limit_activation),
            limit_power=servo.integer("limit_power", d0.limit_power),
        ),
    )

    _check_press(servo, servo_spec)

    est = _Table(source, data, "estimator")
    est.only(_dataclass_keys(EstimatorSpec))
    e0 = base.estimator
    estimator = EstimatorSpec(
        kind=est.text("kind", e0.kind),
        stride=est.integer("stride", e0.stride, least=1),
        window=est.integer("window", e0.window, least=1),
        correction_window=est.integer("correction_window", e0.correction_window, least=1),
        ridge=est.number("ridge", e0.ridge, within=(0.0, math.inf)),
        forgetting=est.number("forgetting", e0.forgetting, within=(0.5, 1.0)),
        gain=est.number("gain", e0.gain, within=(0.01, 1.0)),
    )

    ex = _Table(source, data, "exploration")
    ex.only(("duration_s", "amplitude_deg", "frequency_hz", "ramp_s"))
    x0 = base.exploration
    # Small sinusoids about the start pose: a few degrees at most (the default's largest is
    # 0.9°), at frequencies the LPS samples at least ten times a period.
    exploration = Exploration(
        duration_s=ex.number("duration_s", x0.duration_s, above=0.0),
        amplitude=ex.numbers("amplitude_deg", x0.amplitude, math.pi / 180.0, within=(0.0, 5.0)),
        frequency_hz=ex.numbers("frequency_hz", x0.frequency_hz, within=(0.1, rate / 10.0)),
        ramp_s=ex.number("ramp_s", x0.ramp_s, above=0.0),
    )
    _check_exploration(ex, exploration, lps, rate, estimator.stride)

    guard = _guard(_Table(source, data, "guard"), base.guard, servo_spec.force_setpoint)

    return LpsDrawingSetup(
        world=WorldSpec(
            motion=motion,
            X_BW=world.frame("X_BW", w0.X_BW),
            X_BS=world.frame("X_BS", w0.X_BS),
            X_RP=world.frame("X_RP", w0.X_RP),
            miscalibration=miscalibration,
            contact=contact_spec,
            tip_lps=tip_lps,
            palette_lps=palette_lps,
            force=force_spec,
            loop=loop,
        ),
        servo=servo_spec,
        estimator=estimator,
        exploration=exploration,
        guard=guard,
        robot=cell.text("robot", base.robot),
        task=task,
        start_s=cell.number("start_s", base.start_s, within=(0.0, math.inf)),
        settle_s=cell.number("settle_s", base.settle_s, within=(0.0, math.inf)),
        duration_s=None if math.isnan(duration) else duration,
    )


# > 0: a drawing presses the pen (f*), the press depth f*/k̂ divides by k̂, and a zero speed
# bound would leave the servo nothing to correct with.
_POSITIVE_SERVO_KEYS = ("stiffness_estimate", "force_setpoint", "max_correction_speed")


def _servo_number(table: _Table, key: str, default: float) -> float:
    """A [servo] scalar: ≥ 0, or > 0 for the stiffness guess, the set-point, the speed bound."""
    if key in _POSITIVE_SERVO_KEYS:
        return table.number(key, default, above=0.0)
    return table.number(key, default, within=(0.0, math.inf))


MAX_PRESS_DEPTH = 0.01  # [m] f*/k̂: how far below the paper the model-based run aims


def _check_press(table: _Table, spec: HybridServoSpec) -> None:
    """The model run's press depth f*/k̂ (both > 0, from `_servo_number`): a few millimetres."""
    depth = spec.force_setpoint / spec.stiffness_estimate
    if depth > MAX_PRESS_DEPTH:
        raise table.fail(
            "force_setpoint",
            f"{spec.force_setpoint:g} N over stiffness_estimate {spec.stiffness_estimate:g} N/m "
            f"presses {1e3 * depth:.0f} mm into the paper; at most {1e3 * MAX_PRESS_DEPTH:g} mm",
        )


def _check_exploration(
    table: _Table, spec: Exploration, lps: _Table, rate: float, stride: int
) -> None:
    """The exploration's full swing (after the fade-in, before the fade-out) must give the
    rotation fit enough LPS increments: stride + 10 samples at the least."""
    if not spec.duration_s > 2.0 * spec.ramp_s:
        raise table.fail(
            "duration_s",
            f"{spec.duration_s:g} s must exceed twice ramp_s ({spec.ramp_s:g} s): in and out",
        )
    samples = (spec.duration_s - spec.ramp_s) * rate
    if samples < stride + 10:
        raise table.fail(
            "duration_s",
            f"{spec.duration_s:g} s at [{lps.name}] rate_hz {rate:g} gives {samples:.0f} LPS "
            f"samples before the fade-out; the model's rotation into the LPS frame needs at "
            f"least stride + 10 = {stride + 10}",
        )


_GUARD_KEYS = (  # (GuardSpec field, file key, file unit → SI)
    ("max_force", "max_force_n", 1.0),
    ("max_innovation", "max_innovation_mm", 1e-3),
    ("max_path_error", "max_path_error_mm", 1e-3),
    ("lift", "lift_mm", 1e-3),
    ("lift_speed", "lift_speed_mm_s", 1e-3),
)


def _guard(table: _Table, default: GuardSpec, force_setpoint: float) -> GuardSpec:
    table.only([key for _, key, _ in _GUARD_KEYS])
    values = {
        name: table.number(key, getattr(default, name), scale, above=0.0)
        for name, key, scale in _GUARD_KEYS
    }
    if values["max_force"] <= force_setpoint:
        raise table.fail(
            "max_force_n",
            f"{values['max_force']:g} N must exceed [servo] force_setpoint {force_setpoint:g} N",
        )
    return GuardSpec(**values)


def _motion(source: str, value: object, default: PaletteMotion) -> PaletteMotion:
    if not isinstance(value, Mapping):
        raise ConfigError(f"{source}: [plotter] motion: must be a table like {{ kind = 'arc' }}")
    t = _Table(source, {"motion": value}, "motion")
    t.name = "plotter.motion"
    t.only(("kind", "speed", "extent", "heading_deg", "turn_rate", "turn_amplitude_deg", "seed"))
    kind = t.text("kind", default.kind)
    if kind not in PaletteMotion.KINDS:
        raise t.fail("kind", f"{kind!r}; valid: {', '.join(PaletteMotion.KINDS)}")
    deg = math.pi / 180.0
    return PaletteMotion(
        kind=kind,
        speed=t.number("speed", default.speed),
        extent=t.number("extent", default.extent),
        heading=t.number("heading_deg", default.heading, deg),
        turn_rate=t.number("turn_rate", default.turn_rate),
        turn_amplitude=t.number("turn_amplitude_deg", default.turn_amplitude, deg),
        seed=t.integer("seed", default.seed),
    )
