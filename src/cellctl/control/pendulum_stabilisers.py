"""The thesis's three stabilisers (chapter 8), each on the wrapped angle θ_w and the EKF's
estimate, designed on the frictionless model linearized upright at the 5 ms loop period.

- *PID* (8.1): a PID on θ_w with a PD on the cart's position error, its five gains placed so
  that the linearized loop (with the integral as a fifth state) has the poles in `PidGains`.
- *LQG* (8.2): the discrete LQR on the estimate of the EKF (the Kalman half of the LQG).
- *SMC* (8.3): sliding mode on s = S·z̃ with S from the LQR's Riccati solution (S ∝ Bᵀ·P,
  Utkin's optimal sliding surface), the equivalent control from the nonlinear model, and a
  reaching term −η·sat(s/φ) − λ·s: the boundary layer φ trades chattering for accuracy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from cellctl.control.pendulum_common import saturate, wrap_angle
from cellctl.dynamics.cart_pole import CartPoleParams, upright_linearization
from cellctl.estimation.cart_pole_ekf import EkfEstimate, frictionless_accelerations

LOOP_PERIOD = 0.005  # [s], the thesis's control loop (chapter 9.2, step 6)


def discretize(params: CartPoleParams, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d) of the upright linearization under a zero-order hold of dt [s]."""
    A, B = upright_linearization(params)
    n = 4
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n] = B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n : n + 1]


def dlqr(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(K, P) of the discrete LQR, u = −K·z."""
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return K, P


def _error(estimate: EkfEstimate, x_ref: float) -> np.ndarray:
    z = estimate.state
    return np.array([z.x - x_ref, wrap_angle(z.theta), z.x_dot, z.theta_dot])


@dataclass(frozen=True, kw_only=True)
class LqrWeights:
    q: tuple[float, float, float, float] = (400.0, 400.0, 0.0, 0.0)  # x, θ, ẋ, θ̇
    r: float = 0.02  # [1/N²]


class LqgStabiliser:
    name = "lqg"

    def __init__(
        self, params: CartPoleParams, weights: LqrWeights | None = None, dt: float = LOOP_PERIOD
    ) -> None:
        self.weights = weights or LqrWeights()
        A, B = discretize(params, dt)
        self.K, _ = dlqr(A, B, np.diag(self.weights.q), np.array([[self.weights.r]]))

    def reset(self) -> None:
        pass

    def force(self, estimate: EkfEstimate, x_ref: float) -> float:
        return float(-(self.K @ _error(estimate, x_ref))[0])


@dataclass(frozen=True, kw_only=True)
class PidGains:
    """The closed loop's four poles [1/s] (continuous time, mapped by exp(p·dt)), the integral
    gain and its anti-windup bound.

    On the linear model the integral of θ is not a fifth independent state: integrating
    m·l·ẍ + J·θ̈ = m·g·l·θ gives ∫θ dt = (m·l·ẋ + J·θ̇)/(m·g·l) + c. So the poles are placed
    with the four-state feedback, and the integral's equivalent velocity feedback is taken off
    the PD gains; what it adds is the constant c, the memory of the handover, which the cart
    carries as a small steady-state offset (as the thesis's PID does, section 10.2)."""

    poles: tuple[float, float, float, float] = (-2.5, -3.5, -6.0, -12.0)
    k_i: float = 20.0  # [N/(rad·s)]
    integral_limit: float = 0.05  # [rad·s]


class PidStabiliser:
    name = "pid"

    def __init__(
        self, params: CartPoleParams, gains: PidGains | None = None, dt: float = LOOP_PERIOD
    ) -> None:
        self.gains = gains or PidGains()
        self.dt = dt
        A, B = discretize(params, dt)
        poles = np.exp(np.asarray(self.gains.poles) * dt)
        k = scipy.signal.place_poles(A, B, poles).gain_matrix[0]
        mgl = params.tip_mass * params.gravity * params.tip_distance
        k_i = self.gains.k_i
        # u = −(k_p·θ_w + k_i·∫θ_w + k_d·θ̇) − (k_x·x̃ + k_v·ẋ): a PID on θ_w, a PD on the cart
        self.k_x, self.k_p = float(k[0]), float(k[1])
        self.k_v = float(k[2]) - k_i * params.tip_mass * params.tip_distance / mgl
        self.k_d = float(k[3]) - k_i * params.pendulum_inertia / mgl
        self.k_i = k_i
        self._integral = 0.0

    def reset(self) -> None:
        self._integral = 0.0

    def force(self, estimate: EkfEstimate, x_ref: float) -> float:
        e = _error(estimate, x_ref)
        self._integral = saturate(self._integral + e[1] * self.dt, self.gains.integral_limit)
        pid = self.k_p * e[1] + self.k_i * self._integral + self.k_d * e[3]
        pd = self.k_x * e[0] + self.k_v * e[2]
        return float(-(pid + pd))


@dataclass(frozen=True, kw_only=True)
class SmcGains:
    surface_weights: LqrWeights = LqrWeights()  # the Riccati solution S comes from
    eta: float = 1.0  # [1/s·...] reaching rate of the switching term, in s's unit per s
    boundary: float = 0.05  # φ, the boundary layer in s's unit
    lam: float = 10.0  # [1/s] proportional reaching


class SmcStabiliser:
    name = "smc"

    def __init__(
        self, params: CartPoleParams, gains: SmcGains | None = None, dt: float = LOOP_PERIOD
    ) -> None:
        self.params = params
        self.gains = gains or SmcGains()
        A, B = discretize(params, dt)
        w = self.gains.surface_weights
        _, P = dlqr(A, B, np.diag(w.q), np.array([[w.r]]))
        S = (B.T @ P)[0]
        self.S = S / S[3]  # normalized on θ̇: s = s_x·x̃ + s_θ·θ_w + s_ẋ·ẋ + θ̇

    def reset(self) -> None:
        pass

    def surface(self, estimate: EkfEstimate, x_ref: float) -> float:
        return float(np.dot(self.S, _error(estimate, x_ref)))

    def force(self, estimate: EkfEstimate, x_ref: float) -> float:
        g, p, z = self.gains, self.params, estimate.state
        s = self.surface(estimate, x_ref)
        # ṡ = S·(f(z) + b(z)·F) on the nonlinear frictionless model
        ax0, ath0 = frictionless_accelerations(p, z.theta, z.theta_dot, 0.0)
        ax1, ath1 = frictionless_accelerations(p, z.theta, z.theta_dot, 1.0)
        S = self.S
        drift = S[0] * z.x_dot + S[1] * z.theta_dot + S[2] * ax0 + S[3] * ath0
        gain = S[2] * (ax1 - ax0) + S[3] * (ath1 - ath0)
        if abs(gain) < 1e-9:  # cannot happen near upright; keep the loop finite anyway
            return 0.0
        reach = g.eta * saturate(s / g.boundary, 1.0) + g.lam * s
        return float((-drift - reach) / gain)


def sliding_dynamics_poles(smc: SmcStabiliser, params: CartPoleParams) -> np.ndarray:
    """The continuous linearized loop's eigenvalues on s = 0 under the equivalent control: one
    is 0 (the direction s itself), the other three must be stable."""
    A, B = upright_linearization(params)
    An, Bn = np.asarray(A), np.asarray(B).reshape(4, 1)
    S = smc.S.reshape(1, 4)
    A_eq = (np.eye(4) - Bn @ np.linalg.inv(S @ Bn) @ S) @ An
    return np.linalg.eigvals(A_eq)


STABILISER_NAMES = ("pid", "lqg", "smc")
