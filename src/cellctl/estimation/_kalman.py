"""Per-component polynomial Kalman filters: each component is a value with its first n − 1
derivatives, driven by white noise on the last one (n = 2 constant velocity, 3 constant
acceleration, 4 constant jerk), and measured directly.

All components share the sample times, so the filters run side by side as (C, n) arrays.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from cellctl.geometry import Array


@lru_cache(maxsize=64)
def transition(order: int, dt: float) -> tuple[Array, Array]:
    """F (n, n) and the unit-density process noise Q (n, n) over dt [s] (white noise of unit
    power spectral density on the (n − 1)-th derivative, integrated exactly). Cached: a
    tracker's samples come at a few distinct intervals. Read-only."""
    F, Q = np.zeros((order, order)), np.zeros((order, order))
    for i in range(order):
        for j in range(i, order):
            F[i, j] = dt ** (j - i) / math.factorial(j - i)
        for j in range(order):
            a, b = order - 1 - i, order - 1 - j
            Q[i, j] = dt ** (a + b + 1) / ((a + b + 1) * math.factorial(a) * math.factorial(b))
    F.flags.writeable = Q.flags.writeable = False
    return F, Q


def taylor_weights(order: int, tau: float, derivative: int = 0) -> Array:
    """Weights (n,) that take a state (value, rate, ...) to its `derivative` at τ [s] ahead."""
    w = np.zeros(order)
    for k in range(derivative, order):
        w[k] = tau ** (k - derivative) / math.factorial(k - derivative)
    return w


class PolynomialKalman:
    """C independent filters of order n: state x (C, n), covariance P (C, n, n)."""

    def __init__(self, order: int, measurement_var: Array, process_density: Array) -> None:
        self.order = order
        self.r = np.asarray(measurement_var, dtype=float)  # (C,) [unit²]
        self.q = np.asarray(process_density, dtype=float) ** 2  # (C,) [unit² / s^(2n − 1)]
        self.x = np.zeros((len(self.r), order))
        self.P = np.zeros((len(self.r), order, order))

    def reset(self, z: Array, derivative_var: tuple[float, ...]) -> None:
        """Start at the measurement z (C,), the derivatives at 0 with the given variances."""
        self.x[:] = 0.0
        self.x[:, 0] = z
        for c, r in enumerate(self.r):
            self.P[c] = np.diag((r, *derivative_var[: self.order - 1]))

    def step(self, dt: float, z: Array) -> None:
        """Predict over dt [s], then fold in the measurement z (C,)."""
        F, Q = transition(self.order, dt)
        x = self.x @ F.T
        P = F @ self.P @ F.T + self.q[:, None, None] * Q
        S = P[:, 0, 0] + self.r
        K = P[:, :, 0] / S[:, None]  # (C, n)
        self.x = x + K * (z - x[:, 0])[:, None]
        self.P = P - K[:, :, None] * P[:, None, 0, :]
