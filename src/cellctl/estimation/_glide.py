"""The estimator's output as pieces: each a prediction from one estimate, plus a glide that
takes over continuously from the previous piece and decays onto the prediction.

A piece is y(t) = m(t) + g(t − t0): m the Taylor prediction of the estimate (stamp, x), and the
glide g(τ) = (c0 + c1·τ + c2·τ²)·e^(−ωτ) (a critically damped third-order decay), whose c match
the previous piece's value, rate and acceleration at t0: the output is twice continuously
differentiable, and its jerk is that of m plus g''' — bounded, by slowing ω where needed.
"""

from __future__ import annotations

import math

import numpy as np

from cellctl.estimation._kalman import taylor_weights
from cellctl.geometry import Array


class Piece:
    """One piece of the output over its 6 components (position [m], rotation vector [rad] in
    the chart R·exp(φ))."""

    __slots__ = ("R", "c", "omega", "order", "stamp", "t0", "x")

    def __init__(self, t0: float, stamp: float, x: Array, R: Array, *, omega: float) -> None:
        self.t0, self.stamp, self.R, self.omega = t0, stamp, R, omega
        self.c: Array | None = None  # (3, 6) the glide's coefficients; None: no glide
        self.x = x  # (6, n) Taylor state at stamp
        self.order = x.shape[1]

    def value(self, t: float, horizon: float) -> Array:
        """y(t) (6,); the prediction is held beyond `horizon` [s] after the stamp."""
        tau = min(t - self.stamp, horizon)
        n = self.order
        y: Array = self.x[:, 0] + tau * self.x[:, 1]
        if n > 2:
            y = y + (0.5 * tau * tau) * self.x[:, 2]
        if n > 3:
            y = y + (tau * tau * tau / 6.0) * self.x[:, 3]
        if self.c is not None:
            s = max(t - self.t0, 0.0)
            if self.omega * s < 40.0:
                y = y + math.exp(-self.omega * s) * (self.c[0] + s * self.c[1] + s * s * self.c[2])
        return y

    def state(self, t: float, horizon: float) -> Array:
        """Value, rate and acceleration (3, 6) at t."""
        tau = t - self.stamp
        if tau > horizon:
            out = np.zeros((3, 6))
            out[0] = self.value(t, horizon)
            return out
        W = np.stack([taylor_weights(self.order, tau, d) for d in range(3)])  # (3, n)
        out = W @ self.x.T
        if self.c is not None:
            out = out + glide(self.c, self.omega, max(t - self.t0, 0.0))
        return np.asarray(out)


def glide(c: Array, omega: float, s: float) -> Array:
    """g, g', g'' (3, C) of the glide with coefficients c (3, C) at s [s] after its start."""
    e = math.exp(-omega * s)
    p = c[0] + s * c[1] + s * s * c[2]
    dp = c[1] + 2.0 * s * c[2]
    ddp = 2.0 * c[2]
    return e * np.stack([p, dp - omega * p, ddp - 2.0 * omega * dp + omega * omega * p])


def glide_coefficients(error: Array, omega: float) -> Array:
    """c (3, C) of the glide starting at error (3, C): value, rate, acceleration."""
    e0, e1, e2 = error
    c1 = e1 + omega * e0
    return np.stack([e0, c1, 0.5 * (e2 + 2.0 * omega * c1 - omega * omega * e0)])


def peak_jerk(c: Array, omega: float) -> Array:
    """max over s ≥ 0 of |g'''(s)| (C,): g''' = (d0 + d1·s + d2·s²)·e^(−ωs)."""
    w = omega
    d0 = -6.0 * w * c[2] + 3.0 * w * w * c[1] - w**3 * c[0]
    d1 = 6.0 * w * w * c[2] - w**3 * c[1]
    d2 = -(w**3) * c[2]
    peak = np.abs(d0)
    # Stationary points: (d1 + 2·d2·s) − ω·(d0 + d1·s + d2·s²) = 0, a quadratic in s.
    a, b, k = -w * d2, 2.0 * d2 - w * d1, d1 - w * d0
    disc = np.maximum(b * b - 4.0 * a * k, 0.0)
    for sign in (-1.0, 1.0):
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(np.abs(a) > 1e-300, (-b + sign * np.sqrt(disc)) / (2.0 * a), -k / b)
        s = np.where(np.isfinite(s) & (s > 0.0), s, 0.0)
        peak = np.maximum(peak, np.abs((d0 + d1 * s + d2 * s * s) * np.exp(-w * s)))
    return np.asarray(peak)


def bounded_glide(error: Array, omega: float, max_jerk: Array) -> tuple[Array, float]:
    """The glide's coefficients and rate, ω slowed (to at least ω/10) until its jerk stays
    within max_jerk (C,) in every component."""
    floor = 0.1 * omega
    for _ in range(16):
        c = glide_coefficients(error, omega)
        ratio = float(np.max(peak_jerk(c, omega) / max_jerk))
        if ratio <= 1.0 or omega <= floor:
            return c, omega
        omega = max(omega * min(ratio ** (-1.0 / 3.0), 0.95), floor)
    return glide_coefficients(error, omega), omega
