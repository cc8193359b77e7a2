"""The thesis's extended Kalman filter of the cart-pole (sections 6 and 9.2.1).

State z = (x, θ, ẋ, θ̇) [m, rad, m/s, rad/s]; measurement the quantized (x, θ) of the encoders;
input the force F [N] the controller applied over the last period. The process model is the
frictionless cart-pole (the rig's nominal parameters) by forward Euler at the loop period, its
Jacobian by finite differences. The weights default to the thesis's tuned ones, eqs. 9.1–9.2:
R = diag(0.01, 0.1), Q = diag(1, 1, 50, 50), chosen so that the estimated positions follow the
quantized measurements (the measurement noise is below one count, appendix G) and the
velocities come out like a smoothed numerical derivative (figure 9.4).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from cellctl.dynamics.cart_pole import CartPoleParams, CartPoleState
from cellctl.errors import ConfigError

THESIS_R = (0.01, 0.1)  # eq. 9.1, diagonal: x [m²], θ [rad²]
THESIS_Q = (1.0, 1.0, 50.0, 50.0)  # eq. 9.2, diagonal, per step of the loop
_H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
_FD_STEP = 1e-6  # finite-difference step for the Jacobian, in each state's unit


class EkfEstimate(NamedTuple):
    """What the filter gives the controllers each period."""

    state: CartPoleState  # the estimate after the measurement update
    x_ddot: float  # [m/s²] the model's cart acceleration at the estimate
    theta_ddot: float  # [rad/s²] the model's pendulum acceleration at the estimate


def frictionless_accelerations(
    params: CartPoleParams, theta: float, theta_dot: float, force: float
) -> tuple[float, float]:
    """(ẍ, θ̈) of the frictionless cart-pole under force F [N]."""
    m, arm, J = params.tip_mass, params.tip_distance, params.pendulum_inertia
    s, c = math.sin(theta), math.cos(theta)
    a11, a12, a22 = params.cart_mass + m, m * arm * c, J
    b1 = force + m * arm * s * theta_dot * theta_dot
    b2 = m * params.gravity * arm * s
    det = a11 * a22 - a12 * a12
    return (a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det


class CartPoleEkf:
    """One filter per run; `reset` when the encoders are reset (the `r` command)."""

    def __init__(
        self,
        params: CartPoleParams,
        *,
        dt: float = 0.005,
        q_diag: Sequence[float] = THESIS_Q,
        r_diag: Sequence[float] = THESIS_R,
    ) -> None:
        if len(q_diag) != 4 or len(r_diag) != 2:
            raise ConfigError(
                f"EKF: Q needs 4 diagonal weights and R 2, got {len(q_diag)} and {len(r_diag)}"
            )
        if min(q_diag) < 0.0 or min(r_diag) <= 0.0:
            raise ConfigError(f"EKF: Q must be ≥ 0 and R > 0, got {q_diag!r}, {r_diag!r}")
        if not dt > 0.0:
            raise ConfigError(f"EKF: dt must be > 0 [s], got {dt!r}")
        self.params = params
        self.dt = dt
        self.Q = np.diag(np.asarray(q_diag, dtype=float))
        self.R = np.diag(np.asarray(r_diag, dtype=float))
        self.z = np.zeros(4)
        self.P = np.eye(4)
        self.reset(0.0, math.pi)

    def reset(self, x: float, theta: float) -> None:
        """At rest at the measured (x, θ), the covariance at Q."""
        self.z = np.array([x, theta, 0.0, 0.0])
        self.P = self.Q.copy()

    def _f(self, z: np.ndarray, force: float) -> np.ndarray:
        ax, ath = frictionless_accelerations(self.params, z[1], z[3], force)
        dt = self.dt
        return np.array([z[0] + dt * z[2], z[1] + dt * z[3], z[2] + dt * ax, z[3] + dt * ath])

    def update(self, x_meas: float, theta_meas: float, force: float) -> EkfEstimate:
        """Predict over one period under the force applied during it, then correct with the
        measurement taken at its end."""
        z_pred = self._f(self.z, force)
        F = np.empty((4, 4))
        for k in range(4):
            dz = self.z.copy()
            dz[k] += _FD_STEP
            F[:, k] = (self._f(dz, force) - z_pred) / _FD_STEP
        P = F @ self.P @ F.T + self.Q
        innovation = np.array([x_meas, theta_meas]) - z_pred[:2]
        S = P[:2, :2] + self.R
        K = P[:, :2] @ np.linalg.inv(S)
        self.z = z_pred + K @ innovation
        self.P = (np.eye(4) - K @ _H) @ P
        state = CartPoleState(*(float(v) for v in self.z))
        ax, ath = frictionless_accelerations(self.params, state.theta, state.theta_dot, force)
        return EkfEstimate(state, ax, ath)
