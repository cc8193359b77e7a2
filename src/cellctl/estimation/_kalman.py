"""Per-component polynomial Kalman filters: each component is a value with its first n − 1
derivatives, driven by white noise on the last one (n = 2 constant velocity, 3 constant
acceleration, 4 constant jerk), and measured directly.

All components share the sample times, so the filters run side by side. A covariance does
not depend on the measurements, only on the sample times and the noise: components with the
same measurement and process noise (the three of the position, the three of the rotation
vector) keep the same covariance at every step, so it is propagated once per such group.

The step is written out on floats for four states, a lower order padded with zero states
(their rows of F·P·Fᵀ and of the gain stay exactly zero). On six components numpy's cost per
call was most of the step's time; `transition` keeps the matrices as the reference.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import cast

import numpy as np

from cellctl.geometry import Array

MAX_ORDER = 4
Taylor = tuple[float, float, float, float]  # value and its first three derivatives at a stamp
# The upper triangle of a symmetric 4 × 4 covariance, row by row: 00 01 02 03 11 12 13 22 23 33.
Covariance = tuple[float, float, float, float, float, float, float, float, float, float]
_UPPER = tuple((i, j) for i in range(MAX_ORDER) for j in range(i, MAX_ORDER))
_ZERO: Covariance = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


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


def _noise_terms(order: int) -> tuple[tuple[int, int], ...]:
    """Q's upper triangle, padded to four states, as (power of dt, divisor) per entry: the
    entries of `transition`'s Q, (0, 0) where padded."""
    terms = []
    for i, j in _UPPER:
        a, b = order - 1 - i, order - 1 - j
        if i < order and j < order:
            terms.append((a + b + 1, (a + b + 1) * math.factorial(a) * math.factorial(b)))
        else:
            terms.append((0, 0))
    return tuple(terms)


def covariance_step(
    P: Covariance, dt: float, Q: Sequence[float], q: float, r: float
) -> tuple[Covariance, Taylor]:
    """One predict and update of a covariance: P ← F·P·Fᵀ + q·Q over dt [s] (Q the unit-density
    process noise's upper triangle), then the gain K of a direct measurement of variance r and
    P ← P − K·P₀. Returns (P, K)."""
    f1, f2, f3 = dt, dt**2 / 2, dt**3 / 6
    p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = P
    q00, q01, q02, q03, q11, q12, q13, q22, q23, q33 = Q
    # M = F·P, the entries that F·P·Fᵀ's upper triangle needs (F is the Taylor shift).
    m00 = p00 + f1 * p01 + f2 * p02 + f3 * p03
    m01 = p01 + f1 * p11 + f2 * p12 + f3 * p13
    m02 = p02 + f1 * p12 + f2 * p22 + f3 * p23
    m03 = p03 + f1 * p13 + f2 * p23 + f3 * p33
    m11 = p11 + f1 * p12 + f2 * p13
    m12 = p12 + f1 * p22 + f2 * p23
    m13 = p13 + f1 * p23 + f2 * p33
    m22 = p22 + f1 * p23
    m23 = p23 + f1 * p33
    a00 = m00 + f1 * m01 + f2 * m02 + f3 * m03 + q * q00
    a01 = m01 + f1 * m02 + f2 * m03 + q * q01
    a02 = m02 + f1 * m03 + q * q02
    a03 = m03 + q * q03
    s = a00 + r
    k0, k1, k2, k3 = a00 / s, a01 / s, a02 / s, a03 / s
    a11 = m11 + f1 * m12 + f2 * m13 + q * q11
    a12 = m12 + f1 * m13 + q * q12
    a22 = m22 + f1 * m23 + q * q22
    a13, a23, a33 = m13 + q * q13, m23 + q * q23, p33 + q * q33
    return (
        a00 - k0 * a00,
        a01 - k0 * a01,
        a02 - k0 * a02,
        a03 - k0 * a03,
        a11 - k1 * a01,
        a12 - k1 * a02,
        a13 - k1 * a03,
        a22 - k2 * a02,
        a23 - k2 * a03,
        a33 - k3 * a03,
    ), (k0, k1, k2, k3)


class PolynomialKalman:
    """C independent filters of order n: state x (C, n), covariance P (C, n, n)."""

    def __init__(self, order: int, measurement_var: Array, process_density: Array) -> None:
        if not 1 <= order <= MAX_ORDER:
            raise ValueError(f"PolynomialKalman order {order}; valid: 1 to {MAX_ORDER}")
        self.order = order
        self.r = np.asarray(measurement_var, dtype=float)  # (C,) [unit²]
        self.q = np.asarray(process_density, dtype=float) ** 2  # (C,) [unit² / s^(2n − 1)]
        noises = list(zip(self.r.tolist(), self.q.tolist(), strict=True))
        self._noises = list(dict.fromkeys(noises))  # (r, q) of each covariance group
        self._group = [self._noises.index(rq) for rq in noises]  # (C,) each component's group
        self._terms = _noise_terms(order)
        self._P = [_ZERO] * len(self._noises)
        self._x: list[Taylor] = [(0.0, 0.0, 0.0, 0.0)] * len(noises)

    @property
    def states(self) -> list[Taylor]:
        """Each component's (value, rate, acceleration, jerk) [unit, unit/s, ...], zero past the
        order. A new list at every step, never changed afterwards."""
        return self._x

    @property
    def x(self) -> Array:
        """The state (C, n), read-only; assign a (C, n) array to replace it."""
        x = np.array(self._x)[:, : self.order]
        x.flags.writeable = False
        return x

    @x.setter
    def x(self, value: Array) -> None:
        pad = [0.0] * (MAX_ORDER - self.order)
        rows = np.asarray(value, dtype=float).reshape(len(self._x), self.order).tolist()
        self._x = [cast(Taylor, tuple(row + pad)) for row in rows]

    @property
    def P(self) -> Array:
        """The covariance (C, n, n), read-only."""
        P = np.zeros((len(self._x), MAX_ORDER, MAX_ORDER))
        for c, g in enumerate(self._group):
            for (i, j), v in zip(_UPPER, self._P[g], strict=True):
                P[c, i, j] = P[c, j, i] = v
        P = P[:, : self.order, : self.order]
        P.flags.writeable = False
        return P

    def reset(self, z: Array, derivative_var: tuple[float, ...]) -> None:
        """Start at the measurement z (C,), the derivatives at 0 with the given variances."""
        if len(derivative_var) < self.order - 1:
            raise ValueError(f"{self.order - 1} derivative variances needed, got {derivative_var}")
        v = (*derivative_var[: self.order - 1], 0.0, 0.0, 0.0)
        self._P = [(r, 0.0, 0.0, 0.0, v[0], 0.0, 0.0, v[1], 0.0, v[2]) for r, _ in self._noises]
        self._x = [(value, 0.0, 0.0, 0.0) for value in np.asarray(z, dtype=float).tolist()]

    def step(self, dt: float, z: Sequence[float] | Array) -> None:
        """Predict over dt [s], then fold in the measurement z (C,)."""
        Q = [dt**e / d if d else 0.0 for e, d in self._terms]
        gains = []
        for g, (r, q) in enumerate(self._noises):
            self._P[g], K = covariance_step(self._P[g], dt, Q, q, r)
            gains.append(K)
        f1, f2, f3 = dt, dt**2 / 2, dt**3 / 6
        values = z.tolist() if isinstance(z, np.ndarray) else z
        x = []
        for (x0, x1, x2, x3), g, value in zip(self._x, self._group, values, strict=True):
            k0, k1, k2, k3 = gains[g]
            p0 = x0 + f1 * x1 + f2 * x2 + f3 * x3
            nu = value - p0
            p1, p2 = x1 + f1 * x2 + f2 * x3, x2 + f1 * x3
            x.append((p0 + k0 * nu, p1 + k1 * nu, p2 + k2 * nu, x3 + k3 * nu))
        self._x = x
