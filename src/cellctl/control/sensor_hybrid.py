"""The hybrid force/position sensor servo: the pen follows the path in the palette's plane and
presses with a set force along its normal, from the tool-tip LPS, the force sensor and an
estimated Jacobian. It is the outer loop, run once per LPS sample; the PD joint servo under it
tracks the joint reference it integrates.

Sensor space. The LPS reports the tip p_S in its own frame S; the Jacobian estimator learns
J_S = ∂p_S/∂q from the arm's own motion (J = DF·DQ⁺, `cellctl.estimation`). The palette's
pose in S, X_SP, comes from the same head, so the tip in the palette frame is p_P = X_PS·p_S,
and joint motion moves it by R_PS·J_S·q̇. In the palette's axes the three rows are the hybrid
Jacobian: x_P and y_P, position-controlled, and the normal z_P whose motion changes the pen's
force by −k·ż_P (k the contact stiffness), force-controlled (Raibert–Craig selection):

    u_P = R_PS·v_ff + [ Kp·e_x + Ki·∫e_x,  Kp·e_y + Ki·∫e_y,  −(Kf·e_f + Kfi·∫e_f)/k̂ ]
    q̇  = DLS(R_PS·J_S, u_P) + gradient projection (joint limits, pen upright) + dither

v_ff is the velocity the tip needs in S to stay on the moving path (path velocity carried by
the palette's predicted motion), e the path error at the sample's stamp (latency is the
stamp's business, not a guess), e_f = f* − f. Off the paper (pen up, approach) the normal row
is position-controlled like the others. The joint reference is q_cmd integrated from q̇ and
handed to the PD servo as (q_cmd + q̇·(t − t_k), q̇) until the next sample.

The dither keeps the estimator fed. Drawing moves the joints in the plane's two directions
only; a small sinusoid in the Jacobian's null space (pen tilt and roll about the tip, which
leave the tip where it is) excites two more, without moving the ink.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from cellctl.control.sensor_servo import DlsSpec, dls_step, joint_limit_gradient
from cellctl.errors import ConfigError
from cellctl.geometry import Array


@dataclass(frozen=True)
class HybridServoSpec:
    """Gains of the outer loop. Units: [1/s] for position gains, [1/s²] for integral ones."""

    position_gain: float = 30.0  # [1/s] Kp on the in-plane error
    position_integral: float = 100.0  # [1/s²] Ki
    force_gain: float = 30.0  # [1/s] Kf on the normal force error (through 1/k̂)
    force_integral: float = 200.0  # [1/s²] Kfi
    force_setpoint: float = 1.0  # [N] f*, the pen's pressing force
    stiffness_estimate: float = 800.0  # [N/m] k̂: the controller's guess at the pen's spring
    max_correction_speed: float = 0.1  # [m/s] bound on the feedback part of u (a far start
    # point is approached at this speed, not at Kp × its distance); integrals hold meanwhile
    posture_weight: float = 1.0  # [1/rad] weight of the upright-pen term in ∇H
    dither_velocity: float = 0.05  # [rad/s] peak null-space excitation per dithered joint
    dither_hz: tuple[float, float] = (2.3, 3.1)  # [Hz] on the pitch (q4) and roll (q5)
    dls: DlsSpec = field(default_factory=DlsSpec)

    def __post_init__(self) -> None:
        for name in (
            "position_gain",
            "position_integral",
            "force_gain",
            "force_integral",
            "force_setpoint",
            "max_correction_speed",
            "posture_weight",
            "dither_velocity",
        ):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ConfigError(f"HybridServoSpec.{name}: must be finite and ≥ 0, got {value}")
        if not self.stiffness_estimate > 0.0:
            raise ConfigError(
                f"HybridServoSpec.stiffness_estimate: must be > 0 [N/m], "
                f"got {self.stiffness_estimate}"
            )


class HybridInput(NamedTuple):
    """What the outer loop knows at one LPS sample."""

    t: float  # [s] now (when the sample arrived)
    period: float  # [s] until the next outer tick
    J_S: Array  # (3, 5) [m/rad] the Jacobian of the tip in S (estimated or analytic)
    R_SP: Array  # (3, 3) the palette's axes in S at the sample
    v_ff_S: Array  # (3,) [m/s] the tip velocity in S that keeps it on the moving path
    e_P: Array  # (3,) [m] path − tip in P at the sample's stamp
    force_error: float  # [N] f* − f at the sample's stamp (ignored off the paper)
    pressing: bool  # the pen should be on the paper: the normal row is force-controlled


class HybridOutput(NamedTuple):
    q_ref: Array  # (5,) [rad] the joint reference at `t`
    v_ref: Array  # (5,) [rad/s] its velocity until the next tick
    task_velocity_P: Array  # (3,) [m/s] the task velocity asked for, in P
    sigma_min: float  # [m/rad] of the hybrid Jacobian
    damping: float  # [m/rad] the DLS damping used


class HybridServo:
    """The outer loop's state: the integrated joint reference and the error integrals."""

    def __init__(
        self,
        q0: ArrayLike,
        lower: ArrayLike,
        upper: ArrayLike,
        spec: HybridServoSpec | None = None,
        *,
        pitch: float | None = None,
    ) -> None:
        self.spec = spec or HybridServoSpec()
        self.q_cmd = np.array(q0, dtype=float)
        if self.q_cmd.shape != (5,):
            raise ValueError(f"q0 must be 5 joint angles [rad], got {self.q_cmd.shape}")
        self.lower, self.upper = np.array(lower, dtype=float), np.array(upper, dtype=float)
        # The pen's pitch φ = θ2 + θ3 + θ4 to hold (0: upright); roll θ5 is held where it starts.
        q = self.q_cmd
        self.pitch = float(q[1] + q[2] + q[3]) if pitch is None else pitch
        self.roll = float(q[4])
        self._integral_P = np.zeros(2)  # [m·s]
        self._integral_f = 0.0  # [N·s]
        self._t_ref: float | None = None
        self._v = np.zeros(5)

    def reference(self, t: float) -> tuple[Array, Array]:
        """(q_ref, v_ref) at time t [s]: the last command carried on at its velocity."""
        if self._t_ref is None:
            return self.q_cmd.copy(), np.zeros(5)
        return self.q_cmd + self._v * (t - self._t_ref), self._v.copy()

    def _gradient(self, q: Array) -> Array:
        s = self.spec
        g = joint_limit_gradient(
            q, self.lower, self.upper, s.dls.limit_power, s.dls.limit_activation
        )
        # Posture: ½·w·((φ − φ*)² + (θ5 − θ5*)²); its gradient on θ2..θ4 is w·(φ − φ*) each.
        dphi = float(q[1] + q[2] + q[3]) - self.pitch
        g[1:4] += s.posture_weight * dphi
        g[4] += s.posture_weight * (float(q[4]) - self.roll)
        return g

    def update(self, inp: HybridInput) -> HybridOutput:
        s = self.spec
        q_now, _ = self.reference(inp.t)
        R_PS = np.asarray(inp.R_SP, dtype=float).T
        e = np.asarray(inp.e_P, dtype=float)
        u_P = R_PS @ np.asarray(inp.v_ff_S, dtype=float)
        integral_P = self._integral_P + e[:2] * inp.period
        integral_f = self._integral_f + inp.force_error * inp.period if inp.pressing else 0.0
        correction = np.zeros(3)
        correction[:2] = s.position_gain * e[:2] + s.position_integral * integral_P
        if inp.pressing:
            push = s.force_gain * inp.force_error + s.force_integral * integral_f
            correction[2] = -push / s.stiffness_estimate  # more force: further in (−z)
        else:
            correction[2] = s.position_gain * e[2]
        speed = float(np.linalg.norm(correction))
        if speed > s.max_correction_speed:
            # Saturated: scale the correction down and keep the integrals (anti-windup).
            correction *= s.max_correction_speed / speed
        else:
            self._integral_P, self._integral_f = integral_P, integral_f
        if not inp.pressing:
            self._integral_f = 0.0
        u_P = u_P + correction
        J_P = R_PS @ np.asarray(inp.J_S, dtype=float)
        step = dls_step(J_P, u_P, self._gradient(q_now), s.dls)
        qdot = step.qdot + self._dither(inp.t, J_P, step)
        self.q_cmd, self._v, self._t_ref = q_now, qdot, inp.t
        return HybridOutput(q_now.copy(), qdot.copy(), u_P, step.sigma_min, step.damping)

    def _dither(self, t: float, J_P: Array, step: object) -> Array:
        """Null-space excitation: sinusoids on q4 and q5, projected so the tip does not move."""
        s = self.spec
        if s.dither_velocity == 0.0:
            return np.zeros(5)
        d = np.zeros(5)
        d[3] = s.dither_velocity * math.sin(2 * math.pi * s.dither_hz[0] * t)
        d[4] = s.dither_velocity * math.sin(2 * math.pi * s.dither_hz[1] * t)
        J_pinv = np.linalg.pinv(J_P)
        projected: Array = (np.eye(5) - J_pinv @ J_P) @ d
        return projected
