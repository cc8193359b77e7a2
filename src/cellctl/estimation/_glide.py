"""The estimator's output as pieces: each a prediction from one estimate, plus a glide that
takes over continuously from the previous piece and decays onto the prediction.

A piece is y(t) = m(t) + g(t − t0): m the Taylor prediction of the estimate (stamp, x), and the
glide g(τ) = (c0 + c1·τ + c2·τ²)·e^(−ωτ) (a critically damped third-order decay), whose c match
the previous piece's value, rate and acceleration at t0: the output is twice continuously
differentiable, and its jerk is that of m plus g''' — bounded, by slowing ω where needed.

Everything here is per component on floats: six components are too few for numpy's cost
per call, which was most of the update's time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from cellctl.estimation._kalman import Taylor
from cellctl.geometry import Array

State = tuple[float, float, float]  # value, rate, acceleration of one component
Glide = tuple[float, float, float]  # c0 [unit], c1 [unit/s], c2 [unit/s²] of one component
# max over s ≥ 0 of s·e^(−s) and of s²·e^(−s) (at s = 1 and 2): |g'''| ≤ |d0| + |d1|/(eω) + ...
_PEAK_1, _PEAK_2 = math.exp(-1.0), 4.0 * math.exp(-2.0)
_BOUND_MARGIN = 1.0 - 1e-9  # the bound decides alone only this clear of the limit (rounding)


class Piece:
    """One piece of the output over its 6 components (position [m], rotation vector [rad] in
    the chart R·exp(φ))."""

    __slots__ = ("R", "R_flat", "c", "omega", "stamp", "t0", "x")

    def __init__(
        self,
        t0: float,
        stamp: float,
        x: Sequence[Taylor],
        R: Array,
        *,
        omega: float,
        R_flat: Sequence[float] | None = None,
    ) -> None:
        self.t0, self.stamp, self.R, self.omega = t0, stamp, R, omega
        self.R_flat = R.ravel().tolist() if R_flat is None else R_flat  # R (3, 3) row by row
        self.c: list[Glide] | None = None  # the glide's coefficients per component; None: none
        self.x = x  # per component, the Taylor state at stamp (zero past the filter's order)

    def value(self, t: float, horizon: float) -> list[float]:
        """y(t) (6,); the prediction is held beyond `horizon` [s] after the stamp."""
        tau = min(t - self.stamp, horizon)
        w2, w3 = 0.5 * tau * tau, tau * tau * tau / 6.0
        if self.c is not None:
            s = max(t - self.t0, 0.0)
            if self.omega * s < 40.0:
                e, ss = math.exp(-self.omega * s), s * s
                return [
                    x0 + tau * x1 + w2 * x2 + w3 * x3 + e * (c0 + s * c1 + ss * c2)
                    for (x0, x1, x2, x3), (c0, c1, c2) in zip(self.x, self.c, strict=True)
                ]
        return [x0 + tau * x1 + w2 * x2 + w3 * x3 for x0, x1, x2, x3 in self.x]

    def state(self, t: float, horizon: float) -> list[State]:
        """Value, rate and acceleration at t, per component."""
        tau = t - self.stamp
        if tau > horizon:
            return [(v, 0.0, 0.0) for v in self.value(t, horizon)]
        w2, w3 = tau**2 / 2, tau**3 / 6
        taylor = [
            (x0 + tau * x1 + w2 * x2 + w3 * x3, x1 + tau * x2 + w2 * x3, x2 + tau * x3)
            for x0, x1, x2, x3 in self.x
        ]
        if self.c is None:
            return taylor
        s, w = max(t - self.t0, 0.0), self.omega
        e, two_s, two_w, ww = math.exp(-w * s), 2.0 * s, 2.0 * w, w * w
        out = []
        for (v, rate, acc), (c0, c1, c2) in zip(taylor, self.c, strict=True):
            p, dp = c0 + s * c1 + s * s * c2, c1 + two_s * c2
            ddp = 2.0 * c2
            out.append((v + e * p, rate + e * (dp - w * p), acc + e * (ddp - two_w * dp + ww * p)))
        return out


def glide(c: Glide, omega: float, s: float) -> State:
    """g, g', g'' of the glide with coefficients c at s [s] after its start."""
    c0, c1, c2 = c
    e = math.exp(-omega * s)
    p = c0 + s * c1 + s * s * c2
    dp = c1 + 2.0 * s * c2
    ddp = 2.0 * c2
    return e * p, e * (dp - omega * p), e * (ddp - 2.0 * omega * dp + omega * omega * p)


def glide_coefficients(error: State, omega: float) -> Glide:
    """c of the glide starting at error: value, rate, acceleration."""
    e0, e1, e2 = error
    c1 = e1 + omega * e0
    return e0, c1, 0.5 * (e2 + 2.0 * omega * c1 - omega * omega * e0)


def peak_jerk(c: Glide, omega: float) -> float:
    """max over s ≥ 0 of |g'''(s)|: g''' = (d0 + d1·s + d2·s²)·e^(−ωs)."""
    return _peak(*_jerk_polynomial(c, omega), omega)


def _jerk_polynomial(c: Glide, w: float) -> tuple[float, float, float]:
    """d0, d1, d2 of g''' = (d0 + d1·s + d2·s²)·e^(−ωs)."""
    c0, c1, c2 = c
    w3 = w**3
    return -6.0 * w * c2 + 3.0 * w * w * c1 - w3 * c0, 6.0 * w * w * c2 - w3 * c1, -w3 * c2


def _peak(d0: float, d1: float, d2: float, w: float) -> float:
    """max over s ≥ 0 of |(d0 + d1·s + d2·s²)·e^(−ωs)|: at s = 0 or a stationary point."""
    peak = abs(d0)
    # Stationary points: (d1 + 2·d2·s) − ω·(d0 + d1·s + d2·s²) = 0, a quadratic in s.
    a, b, k = -w * d2, 2.0 * d2 - w * d1, d1 - w * d0
    root = math.sqrt(max(b * b - 4.0 * a * k, 0.0))
    for sign in (-1.0, 1.0):
        if abs(a) > 1e-300:
            s = (-b + sign * root) / (2.0 * a)
        elif b != 0.0:
            s = -k / b
        else:
            continue  # no stationary point
        if math.isfinite(s) and s > 0.0:
            peak = max(peak, abs((d0 + d1 * s + d2 * s * s) * math.exp(-w * s)))
    return peak


def _jerk_ratio(c: Sequence[Glide], w: float, max_jerk: Sequence[float]) -> float:
    """max over the components of peak_jerk / max_jerk where it may pass 1; 0 if it can
    nowhere (the bound |d0| + |d1|/(eω) + 4|d2|/(eω)² is within the limit everywhere)."""
    w3, k6, k3, kk = w**3, -6.0 * w, 3.0 * w * w, 6.0 * w * w
    b1, b2 = _PEAK_1 / w, _PEAK_2 / (w * w)
    ratio = 0.0
    for (c0, c1, c2), limit in zip(c, max_jerk, strict=True):
        d0, d1, d2 = k6 * c2 + k3 * c1 - w3 * c0, kk * c2 - w3 * c1, -w3 * c2
        if abs(d0) + b1 * abs(d1) + b2 * abs(d2) > limit * _BOUND_MARGIN:
            ratio = max(ratio, _peak(d0, d1, d2, w) / limit)
    return ratio


def bounded_glide(
    error: Sequence[State], omega: float, max_jerk: Sequence[float]
) -> tuple[list[Glide], float]:
    """The glide's coefficients (per component) and rate, ω slowed (to at least ω/10) until
    its jerk stays within max_jerk in every component."""
    floor = 0.1 * omega
    for _ in range(16):
        c = [glide_coefficients(e, omega) for e in error]
        ratio = _jerk_ratio(c, omega, max_jerk)
        if ratio <= 1.0 or omega <= floor:
            return c, omega
        omega = max(omega * min(ratio ** (-1.0 / 3.0), 0.95), floor)
    return [glide_coefficients(e, omega) for e in error], omega
