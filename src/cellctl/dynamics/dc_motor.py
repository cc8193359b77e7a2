"""The DC-motor friction bench of seed 002's dither paper: motor, servo amplifier, encoder.

    J·q̈ = τ − Σ friction(q, q̇)            the AxisModel's terms, Karnopp stick-slip
    τ = amplifier(u)                        a low-pass on the commanded torque u
    q̂ = floor(q / resolution)·resolution    an incremental encoder

The paper's simulated friction (its equation 2, after Adams & Payandeh) is, while slipping,

    τ_slip = sgn(q̇)·[kα + (τ_slip,0 − kα)·(1 − e^(−a·|q̇|))] + b·q̇

with τ_slip,0 = 0.8 N·m, kα = 15 × 0.1 = 1.5 N·m (the maximum static friction), a = 0.5 s/rad
and b = 0.01 N·m·s/rad; that is plant-model.md's `stribeck` with fc = 0.8, fs = 1.5,
vs = 1/a = 2 rad/s, delta = 1, plus `viscous` b = 0.01. The paper's stick branch (a stiff
term k·(…) below α; its text is garbled) is replaced by Karnopp's rigid stick at the same
breakaway kα = 1.5 N·m, as AxisPlant does.

`BatchAxisPlant` integrates B independent copies of one axis at once, with numpy across the
batch: the same equations, step and stick-slip rules as `AxisPlant` (semi-implicit Euler at
dt / substeps, Karnopp), so a grid of controller settings is one simulation. The amplifier is
integrated exactly (zero-order hold of u over each substep).

Units: q [rad], v [rad/s], torques [N·m], inertia [kg·m²], time [s], frequencies [Hz].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import expm

from cellctl.effects import AxisModel, CoulombPosition, Effect, Stribeck, Viscous
from cellctl.errors import ConfigError
from cellctl.geometry import Array

AMPLIFIER_ORDERS = (0, 1, 2)  # ideal, first-order, second-order Butterworth


@dataclass(frozen=True)
class ServoAmplifier:
    """The drive between the servo's torque command and the motor: a low-pass and a limit.

    order 0 is ideal (τ = u); 1 is ω/(s + ω); 2 is the Butterworth ω²/(s² + √2·ω·s + ω²). Both
    low-passes are 3 dB down at `bandwidth_hz`. The servo clips its command to ±torque_limit.
    """

    bandwidth_hz: float = 120.0  # [Hz] −3 dB frequency
    order: int = 2  # 0, 1 or 2
    torque_limit: float = 3.0  # [N·m] peak torque command

    def __post_init__(self) -> None:
        if self.order not in AMPLIFIER_ORDERS:
            raise ConfigError(
                f"ServoAmplifier: order must be one of {AMPLIFIER_ORDERS}, got {self.order!r}"
            )
        if not (math.isfinite(self.bandwidth_hz) and self.bandwidth_hz > 0.0):
            raise ConfigError(f"ServoAmplifier: bandwidth_hz must be > 0, got {self.bandwidth_hz}")
        if not (math.isfinite(self.torque_limit) and self.torque_limit > 0.0):
            raise ConfigError(f"ServoAmplifier: torque_limit must be > 0, got {self.torque_limit}")

    def response(self, frequency_hz: ArrayLike) -> Array:
        """|H(j·2πf)| [-], the shape of frequency_hz."""
        x = np.asarray(frequency_hz, dtype=float) / self.bandwidth_hz
        if self.order == 0:
            return np.ones_like(x)
        if self.order == 1:
            return np.asarray(1.0 / np.sqrt(1.0 + x * x))
        return np.asarray(1.0 / np.sqrt(1.0 + x**4))

    def transition(self, h: float) -> tuple[Array, Array]:
        """(Φ, Γ) of the exact discretization over a step h [s]: x ← Φ·x + Γ·u, τ = x[0]."""
        w = 2.0 * math.pi * self.bandwidth_hz
        if self.order == 0:
            return np.zeros((0, 0)), np.zeros(0)
        if self.order == 1:
            a = math.exp(-w * h)
            return np.array([[a]]), np.array([1.0 - a])
        m = np.array([[0.0, 1.0, 0.0], [-w * w, -math.sqrt(2.0) * w, w * w], [0.0, 0.0, 0.0]])
        e = expm(m * h)
        return e[:2, :2].copy(), e[:2, 2].copy()


@dataclass(frozen=True)
class Encoder:
    """An incremental encoder: floor(q / resolution)·resolution, like ArmPlant's."""

    counts_per_rev: int  # [counts/rev] at the measured shaft

    def __post_init__(self) -> None:
        if self.counts_per_rev <= 0:
            raise ConfigError(f"Encoder: counts_per_rev must be > 0, got {self.counts_per_rev}")

    @property
    def resolution(self) -> float:
        """One count [rad]."""
        return 2.0 * math.pi / self.counts_per_rev

    def read(self, q: ArrayLike) -> Array:
        """The reading [rad] of true angles q [rad], their shape."""
        r = self.resolution
        out: Array = np.floor(np.asarray(q, dtype=float) / r) * r
        return out


def paper_friction() -> tuple[Effect, ...]:
    """The paper's simulated friction: stribeck fc 0.8, fs 1.5, vs 2, delta 1; viscous 0.01."""
    return (Stribeck(fc=0.8, fs=1.5, vs=2.0, delta=1.0), Viscous(b=0.01))


def dc_motor_model(inertia: float = 0.0011) -> AxisModel:
    """The bench's true axis: the paper's inertia [kg·m²] and friction, input a torque [N·m]."""
    return AxisModel(
        name="dc-motor bench (seed 002, dither paper's simulation)",
        input="u",
        coordinate="q",
        inertia=inertia,
        gain=1.0,
        effects=paper_friction(),
    )


class BatchAxisPlant:
    """B independent copies of one axis behind one amplifier design, stepped together.

    `step(u)` holds the commands u (B,) [N·m] for one dt, integrated in `substeps` steps of
    h = dt / substeps, each exactly as AxisPlant steps at h: the amplifier output τ goes through
    the model's gain, deadzones and torque saturations, then semi-implicit Euler with Karnopp
    stick-slip. A model with an input delay is refused (the amplifier is the bench's lag).
    """

    def __init__(
        self,
        model: AxisModel,
        amplifier: ServoAmplifier,
        *,
        batch: int,
        dt: float,
        substeps: int = 10,
        q0: float = 0.0,
        v_stick: float = 1e-9,
    ) -> None:
        if model.delay_seconds:
            raise ConfigError(
                f"BatchAxisPlant: axis model {model.name!r} has an input delay; use AxisPlant"
            )
        if batch < 1 or substeps < 1 or not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(
                f"BatchAxisPlant: need batch, substeps ≥ 1 and dt > 0 [s], got "
                f"{batch}, {substeps}, {dt}"
            )
        self.model = model
        self.amplifier = amplifier
        self.batch = batch
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps  # [s]
        phi, gamma = amplifier.transition(self.h)
        self._order = len(gamma)
        full_phi, full_gamma = np.zeros((2, 2)), np.zeros(2)
        full_phi[: self._order, : self._order], full_gamma[: self._order] = phi, gamma
        self._p = full_phi.ravel().tolist()  # Φ00, Φ01, Φ10, Φ11, zero-padded to order 2
        self._g = full_gamma.tolist()  # Γ0, Γ1
        self._v_stick = float(v_stick)
        friction = model.friction_effects
        self._friction_effects = friction
        self._sticky = any(type(e).breakaway is not Effect.breakaway for e in friction)
        # The at-rest levels of position-independent kinds are two numbers per direction:
        # tabulated once, ((breakaway −, +), (at-rest friction −, +)).
        self._rest_table: tuple[tuple[float, float], tuple[float, float]] | None = None
        if not any(isinstance(e, CoulombPosition) for e in friction):
            self._rest_table = (
                (float(model.breakaway(0.0, -1.0)), float(model.breakaway(0.0, 1.0))),
                (float(model.at_rest_friction(0.0, -1.0)), float(model.at_rest_friction(0.0, 1.0))),
            )
        self._inv_inertia = 1.0 / model.inertia
        self.q = np.full(batch, float(q0))  # [rad]
        self.v = np.zeros(batch)  # [rad/s]
        self.stuck = np.zeros(batch, dtype=bool)
        self.tau = np.zeros(batch)  # [N·m] amplifier output at the end of the last substep
        self._x = np.zeros((self._order, batch))  # amplifier state (order, B)

    def step(self, u: ArrayLike) -> None:
        """Advance one dt with the commands u (B,) [N·m] held."""
        cmd = np.broadcast_to(np.asarray(u, dtype=float), (self.batch,))
        order = self._order
        p00, p01, p10, p11 = self._p
        g0, g1 = self._g
        for _ in range(self.substeps):
            if order == 2:
                x0, x1 = self._x
                self._x = np.stack([p00 * x0 + p01 * x1 + g0 * cmd, p10 * x0 + p11 * x1 + g1 * cmd])
                out = self._x[0]
            elif order == 1:
                self._x = p00 * self._x + g0 * cmd
                out = self._x[0]
            else:
                out = cmd
            self.tau = out
            self._advance(out)

    def _friction(self, q: Array, v: Array) -> Array:
        total: Array = np.asarray(self._friction_effects[0].torque(q, v), dtype=float)
        for e in self._friction_effects[1:]:
            total = total + e.torque(q, v)
        return total

    def _at_rest(self, q: Array, d: Array) -> tuple[Array, Array]:
        """(breakaway, at-rest friction) [N·m] for push directions d (B,) of ±1 or 0."""
        if self._rest_table is not None:
            (b_neg, b_pos), (f_neg, f_pos) = self._rest_table
            return (
                np.where(d > 0.0, b_pos, np.where(d < 0.0, b_neg, 0.0)),
                np.where(d > 0.0, f_pos, np.where(d < 0.0, f_neg, 0.0)),
            )
        m = self.model
        return (
            np.asarray(m.breakaway(q, d), dtype=float),
            np.asarray(m.at_rest_friction(q, d), dtype=float),
        )

    def _advance(self, tau_amp: Array) -> None:
        """One substep of AxisPlant._advance, vectorized across the batch."""
        m, h = self.model, self.h
        q, v = self.q, self.v
        tau = tau_amp
        if m.deadzones:
            tau = np.asarray(m.input_transform(tau), dtype=float)
        if m.gain != 1.0:
            tau = m.gain * tau
        for sat in m.saturations:
            tau = np.asarray(sat.limit(tau, v), dtype=float)
        net = tau
        if m.conservative_effects:
            net = tau - np.asarray(m.conservative_torque(q), dtype=float)
        fr = self._friction(q, v) if self._friction_effects else 0.0
        v1 = v + (net - fr) * (self._inv_inertia * h)
        if not self._sticky:
            self.q, self.v = q + v1 * h, v1
            return
        rest = self.stuck | (np.abs(v) < self._v_stick)
        slipping = ~rest & (v1 * v > 0.0)
        crossing = ~rest & ~slipping  # v reaches or crosses zero within the substep
        t_left = np.where(crossing, h * (-v1 / np.where(crossing, v - v1, 1.0)), h)
        v_base = np.where(rest, v, 0.0)
        d = np.sign(net)
        breakaway, rest_friction = self._at_rest(q, d)
        a_rest = (net - rest_friction) * self._inv_inertia
        # held by static friction, or kinetic friction above the push: it does not move
        held = (np.abs(net) <= breakaway) | (a_rest * d <= 0.0)
        v_rest = v_base + a_rest * t_left
        self.v = np.where(slipping, v1, np.where(held, 0.0, v_rest))
        self.q = np.where(slipping, q + v1 * h, np.where(held, q, q + v_rest * h))
        self.stuck = ~slipping & held


class BenchAxis:
    """One bench axis as an identification rig (cellctl.identify.experiments.AxisRig).

    The amplifier in floats and the motor as an `AxisPlant` at dt / substeps, read by the encoder:
    the reference BatchAxisPlant is tested against. `step(u)` clips u to the amplifier's limit.
    """

    def __init__(
        self,
        model: AxisModel,
        amplifier: ServoAmplifier,
        encoder: Encoder,
        *,
        dt: float,
        substeps: int = 10,
    ) -> None:
        from cellctl.dynamics.axis import AxisPlant

        self._dt = float(dt)
        self._substeps = int(substeps)
        phi, gamma = amplifier.transition(self._dt / self._substeps)
        self._phi = phi.tolist()
        self._gamma = gamma.tolist()
        self._x = [0.0] * len(self._gamma)
        self._limit = amplifier.torque_limit
        self._encoder = encoder
        self.plant = AxisPlant(model, self._dt / self._substeps)

    @property
    def dt(self) -> float:
        """The sample period [s]."""
        return self._dt

    def reset(self, q0: float = 0.0) -> float:
        """At rest at q0 [rad], the amplifier discharged; the encoder reading there."""
        self._x = [0.0] * len(self._gamma)
        return float(self._encoder.read(self.plant.reset(q0).q))

    def step(self, u: float) -> float:
        """Hold the command u [N·m] (clipped to the limit) for one dt; the reading at its end."""
        cmd = min(max(float(u), -self._limit), self._limit)
        phi, gamma = self._phi, self._gamma
        q = self.plant.state.q
        for _ in range(self._substeps):
            if len(gamma) == 2:
                x0, x1 = self._x
                self._x = [
                    phi[0][0] * x0 + phi[0][1] * x1 + gamma[0] * cmd,
                    phi[1][0] * x0 + phi[1][1] * x1 + gamma[1] * cmd,
                ]
                tau = self._x[0]
            elif len(gamma) == 1:
                self._x = [phi[0][0] * self._x[0] + gamma[0] * cmd]
                tau = self._x[0]
            else:
                tau = cmd
            q = self.plant.step(tau).q
        return float(self._encoder.read(q))
