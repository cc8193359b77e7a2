"""The PD joint servo with gravity compensation and optional friction feedforward.

Shaped like a ruckig cycle: one `update()` per tick at a fixed dt, an input in, an output out
that says what was actually commanded and whether it saturated, so a recording of outputs feeds
identification directly.

    τ = Kp·(q_ref − q̂) + Kd·(q̇_ref − q̂̇) + M(q̂)·q̈_ref + g(q̂) + f̂(q̇_ref)

q̂ is the encoder reading. q̂̇ is its backward difference through a first-order low-pass (one
encoder count at 10 kHz is ≈ 0.9 rad/s on the CRS waist, so the raw difference is unusable).
Friction feedforward is evaluated at the *reference* velocity: evaluated at the measured one,
its sign would chatter at every reversal. The inertial feedforward M(q̂)·q̈_ref and gravity come
from one pinocchio RNEA call; without the inertial part, the lag that friction feedforward
removes partly cancelled the lag of inertia, and feedforward could make a joint worse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from cellctl.dynamics.arm_plant import JointFriction
from cellctl.geometry import Array

if TYPE_CHECKING:
    from cellctl.control.friction_compensation import Compensation


@dataclass(frozen=True)
class PDGains:
    """Per-joint gains."""

    kp: Array  # (n,) [N·m/rad]
    kd: Array  # (n,) [N·m·s/rad]

    @classmethod
    def from_bandwidth(
        cls, model: pin.Model, q: Array, bandwidth_hz: float = 15.0, damping: float = 1.0
    ) -> PDGains:
        """Gains placing each joint, decoupled, at ω = 2π·bandwidth with damping ratio ζ.

        The joint inertia is the mass-matrix diagonal at q (armature included): Kp = J·ω²,
        Kd = 2·ζ·J·ω.
        """
        data = model.createData()
        inertia = np.diag(pin.crba(model, data, np.asarray(q, dtype=float))).copy()
        w = 2.0 * math.pi * bandwidth_hz
        return cls(kp=inertia * w * w, kd=2.0 * damping * inertia * w)


class ServoOutput(NamedTuple):
    """One servo tick's result."""

    tau: Array  # (n,) [N·m] commanded torque, after the limit
    tau_unlimited: Array  # (n,) [N·m] what the law asked for
    saturated: Array  # (n,) bool
    error: Array  # (n,) [rad] q_ref − q̂
    velocity: Array  # (n,) [rad/s] the servo's velocity estimate q̂̇


class JointServo:
    """PD + gravity compensation (+ friction feedforward) on encoder readings."""

    def __init__(
        self,
        model: pin.Model,
        gains: PDGains,
        *,
        dt: float,
        torque_limit: Array,
        gravity_compensation: bool = True,
        friction_feedforward: JointFriction | None = None,
        velocity_cutoff_hz: float = 150.0,
        position_limits: tuple[Array, Array] | None = None,
        velocity_limit: Array | None = None,
        compensation: Compensation | None = None,
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.gains = gains
        self.dt = float(dt)
        self.torque_limit = np.array(torque_limit, dtype=float)
        self.gravity_compensation = gravity_compensation
        self.friction_feedforward = friction_feedforward
        # First-order low-pass on the backward difference: y += α·(x − y), α = dt / (dt + 1/ω_c).
        self._alpha = self.dt / (self.dt + 1.0 / (2.0 * math.pi * velocity_cutoff_hz))
        self._keep, self._gain = 1.0 - self._alpha, self._alpha / self.dt
        self._q_prev: Array | None = None
        self._v_est = np.zeros(model.nv)
        self._zero = np.zeros(model.nv)
        # The servo is the last word on limits: whatever a planner asks, the reference it servos
        # on stays inside the joint range and the speed limit, and the torque inside the drive's.
        self._lower: Array | None = None
        self._upper: Array | None = None
        if position_limits is not None:
            self._lower = np.array(position_limits[0], dtype=float)
            self._upper = np.array(position_limits[1], dtype=float)
        self._v_limit = None if velocity_limit is None else np.array(velocity_limit, float)
        # Optional friction compensation (dither, a model compensator; friction_compensation.py),
        # added before the torque limit. Its time is the servo's: ticks since reset × dt.
        self.compensation = compensation
        self._ticks = 0

    def reset(self) -> None:
        self._q_prev = None
        self._v_est = np.zeros(self.model.nv)
        self._ticks = 0

    def update(
        self, q_measured: Array, q_ref: Array, v_ref: Array, a_ref: Array | None = None
    ) -> ServoOutput:
        """One tick: encoder angles (n,) [rad], reference angles (n,) [rad], velocities [rad/s]."""
        if self._q_prev is not None:
            # v̂ ← v̂ + α·((q − q_prev)/dt − v̂), with α/dt folded into one constant
            self._v_est = self._keep * self._v_est + self._gain * (q_measured - self._q_prev)
        self._q_prev = q_measured
        if self._lower is not None and self._upper is not None:
            q_ref = np.minimum(np.maximum(q_ref, self._lower), self._upper)
        if self._v_limit is not None:
            v_ref = np.minimum(np.maximum(v_ref, -self._v_limit), self._v_limit)
        error = q_ref - q_measured
        tau = self.gains.kp * error + self.gains.kd * (v_ref - self._v_est)
        feedback = tau
        if a_ref is not None and self.gravity_compensation:
            tau = tau + pin.rnea(self.model, self.data, q_measured, self._zero, a_ref)
        elif a_ref is not None:  # M(q̂)·q̈_ref alone: RNEA less its gravity part
            inertial = pin.rnea(self.model, self.data, q_measured, self._zero, a_ref).copy()
            tau = tau + inertial - pin.computeGeneralizedGravity(self.model, self.data, q_measured)
        elif self.gravity_compensation:
            tau = tau + pin.computeGeneralizedGravity(self.model, self.data, q_measured)
        if self.friction_feedforward is not None:
            tau = tau + self.friction_feedforward.torque(v_ref)
        if self.compensation is not None:
            t = self._ticks * self.dt
            tau = tau + self.compensation.torque(t, q_measured, self._v_est, feedback)
        self._ticks += 1
        limit = self.torque_limit
        limited = np.minimum(np.maximum(tau, -limit), limit)
        return ServoOutput(limited, tau, limited != tau, error, self._v_est)
