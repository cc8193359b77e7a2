"""Friction compensation a joint servo adds to its torque: dither and a model-based compensator.

The two techniques of seed 002's dither paper, as composable options of `JointServo`
(`compensation=`) and of the study's batch bench:

- `Dither`: a sinusoid A·sin(2π·f·t + φ) added to the command. It is sampled at the servo's
  rate like the rest of the command, so at a 1 kHz servo a dither above 500 Hz aliases (1000 Hz
  samples to the constant A·sin φ).
- `ModelCompensator`: the friction an axis model predicts, added to cancel it
  (Armstrong-Hélouvry's static model, the paper's equation 3). Moving (|v̂| > v_rest), the model's
  friction at the measured velocity; at rest, the torque the feedback asks for, up to the model's
  breakaway: the model says static friction balances the applied torque, so the compensator
  doubles a push smaller than the breakaway and adds the breakaway to a larger one.
- `FrictionCompensation`: either, or both, summed.

Everything is vectorized: a torque has the shape of `tau_feedback`, (n,) for an n-joint servo or
(B,) for a batch of independent single axes; the parameters broadcast against it, so a batch can
give every element its own dither and switch the compensator per element with `scale`.

Units: t [s], q [rad], v [rad/s], torques [N·m], frequencies [Hz], phases [rad].
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from cellctl.effects import AxisModel, Effect, Stribeck, Viscous
from cellctl.errors import ConfigError
from cellctl.geometry import Array


class Compensation(Protocol):
    """A torque a servo adds to its feedback law before the torque limit."""

    def torque(self, t: float, q_measured: Array, v_measured: Array, tau_feedback: Array) -> Array:
        """The added torque [N·m], the shape of tau_feedback.

        t is the servo's time since its first tick [s]; q_measured [rad] and v_measured [rad/s]
        are what the servo sees (encoder, filtered difference); tau_feedback [N·m] is the PD part
        of the law, the torque pushing the joint before any compensation.
        """
        ...


def _frozen(x: ArrayLike) -> Array:
    a = np.array(x, dtype=np.float64)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, init=False)
class Dither:
    """A·sin(2π·f·t + φ); amplitude, frequency and phase broadcast against the joints (or batch)."""

    amplitude: Array  # [N·m], ≥ 0
    frequency_hz: Array  # [Hz], ≥ 0
    phase: Array  # [rad]

    def __init__(
        self, amplitude: ArrayLike, frequency_hz: ArrayLike, phase: ArrayLike = 0.0
    ) -> None:
        a, f, p = _frozen(amplitude), _frozen(frequency_hz), _frozen(phase)
        for name, x in (("amplitude", a), ("frequency_hz", f), ("phase", p)):
            if not np.all(np.isfinite(x)):
                raise ConfigError(f"Dither: {name} must be finite, got {x}")
        if np.any(a < 0.0) or np.any(f < 0.0):
            raise ConfigError(f"Dither: amplitude and frequency must be ≥ 0, got {a}, {f}")
        object.__setattr__(self, "amplitude", a)
        object.__setattr__(self, "frequency_hz", f)
        object.__setattr__(self, "phase", p)

    def torque(self, t: float, q_measured: Array, v_measured: Array, tau_feedback: Array) -> Array:
        """The dither at time t [N·m], broadcast to the shape of tau_feedback."""
        d: Array = self.amplitude * np.sin((2.0 * math.pi * t) * self.frequency_hz + self.phase)
        return np.broadcast_to(d, np.shape(tau_feedback))


@dataclass(frozen=True, init=False)
class ModelCompensator:
    """The friction of `effects` at the measured velocity, added to cancel it.

    Moving (|v̂| > v_rest): Σ effect terms(q̂, v̂). At rest: τ_fb clipped to ± the effects'
    breakaway in the direction of τ_fb. `scale` multiplies the result (broadcast): a 0/1 mask
    picks the joints (or batch elements) it acts on.
    """

    effects: tuple[Effect, ...]
    v_rest: float  # [rad/s] |v̂| at or below which the joint counts as at rest
    scale: Array  # [-] multiplies the torque, broadcast (a 0/1 mask of joints or elements)

    def __init__(
        self, effects: Iterable[Effect], *, v_rest: float = 0.02, scale: ArrayLike = 1.0
    ) -> None:
        fx = tuple(effects)
        bad = [e.kind for e in fx if not e.is_friction]
        if bad:
            raise ConfigError(
                f"ModelCompensator: only friction kinds compensate, got {', '.join(bad)}"
            )
        if not (math.isfinite(v_rest) and v_rest >= 0.0):
            raise ConfigError(f"ModelCompensator: v_rest must be finite and ≥ 0, got {v_rest}")
        object.__setattr__(self, "effects", fx)
        object.__setattr__(self, "v_rest", float(v_rest))
        object.__setattr__(self, "scale", _frozen(scale))

    @classmethod
    def coulomb_stribeck(
        cls,
        *,
        fc: float,
        fs: float,
        vs: float,
        delta: float = 2.0,
        b: float = 0.0,
        v_rest: float = 0.02,
        scale: ArrayLike = 1.0,
    ) -> ModelCompensator:
        """The paper's compensator: (fc + (fs − fc)·exp(−|v/vs|^δ))·sgn v + b·v [N·m]."""
        return cls(
            (Stribeck(fc=fc, fs=fs, vs=vs, delta=delta), Viscous(b=b)), v_rest=v_rest, scale=scale
        )

    @classmethod
    def from_axis_model(
        cls, model: AxisModel, *, v_rest: float = 0.02, scale: ArrayLike = 1.0
    ) -> ModelCompensator:
        """The friction terms of an (identified) axis model, e.g. `cellctl model diagnose --out`."""
        if not model.friction_effects:
            raise ConfigError(f"axis model {model.name!r} holds no friction to compensate")
        return cls(model.friction_effects, v_rest=v_rest, scale=scale)

    def with_scale(self, scale: ArrayLike) -> ModelCompensator:
        """The same compensator with another mask."""
        return ModelCompensator(self.effects, v_rest=self.v_rest, scale=scale)

    def torque(self, t: float, q_measured: Array, v_measured: Array, tau_feedback: Array) -> Array:
        """The predicted friction [N·m], the shape of tau_feedback."""
        q, v = np.asarray(q_measured, float), np.asarray(v_measured, float)
        fb = np.asarray(tau_feedback, float)
        moving = sum((np.asarray(e.torque(q, v), float) for e in self.effects), np.zeros(fb.shape))
        d = np.sign(fb)
        limit = sum(
            (np.asarray(e.breakaway(q, d), float) for e in self.effects), np.zeros(fb.shape)
        )
        at_rest = np.clip(fb, -limit, limit)
        out: Array = self.scale * np.where(np.abs(v) > self.v_rest, moving, at_rest)
        return out


@dataclass(frozen=True)
class FrictionCompensation:
    """Dither, a model compensator, both or neither: what the servo's `compensation=` takes."""

    dither: Dither | None = None
    compensator: ModelCompensator | None = None

    def torque(self, t: float, q_measured: Array, v_measured: Array, tau_feedback: Array) -> Array:
        """The sum of the options that are on [N·m], the shape of tau_feedback."""
        out: Array = np.zeros(np.shape(tau_feedback))
        if self.compensator is not None:
            out = out + self.compensator.torque(t, q_measured, v_measured, tau_feedback)
        if self.dither is not None:
            out = out + self.dither.torque(t, q_measured, v_measured, tau_feedback)
        return out
