"""The ball in flight: gravity and, optionally, quadratic air drag, and where it meets the sphere
of cradle positions.

    p̈ = −g·ẑ − k·|ṗ|·ṗ           k = ρ·Cd·A / (2m) [1/m]; k = 0 is the report's drag-free ball

Without drag a step is exact; with drag it is a semi-implicit Euler step (drag is a few percent of
gravity for a table-tennis-sized ball at 4 m/s, so 1 ms steps are plenty).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cellctl.geometry import Array

PREDICTION_DT = 1e-3  # [s] sampling of a predicted flight
LEAVE_TIME = 0.1  # [s] a crossing sooner than this after release is the release itself


class BallState(NamedTuple):
    p: Array  # (3,) [m] centre in W
    v: Array  # (3,) [m/s]


def step(ball: BallState, dt: float, g: float, drag: float) -> BallState:
    """The ball dt [s] later."""
    p, v = ball
    if drag == 0.0:
        v1 = v + np.array([0.0, 0.0, -g * dt])
        return BallState(p + 0.5 * (v + v1) * dt, v1)
    a = np.array([0.0, 0.0, -g]) - drag * float(np.linalg.norm(v)) * v
    v1 = v + a * dt
    return BallState(p + v1 * dt, v1)


def flight(ball: BallState, duration: float, g: float, drag: float) -> tuple[Array, Array, Array]:
    """Times (N,), positions (N, 3) and velocities (N, 3) every PREDICTION_DT from now."""
    n = math.ceil(duration / PREDICTION_DT) + 1
    t = np.arange(n, dtype=np.float64) * PREDICTION_DT
    if drag == 0.0:
        gz = np.array([0.0, 0.0, -g])
        p = ball.p + np.outer(t, ball.v) + 0.5 * np.outer(t * t, gz)
        v = ball.v + np.outer(t, gz)
        return t, p, v
    p, v = np.empty((n, 3)), np.empty((n, 3))
    state = ball
    for i in range(n):
        p[i], v[i] = state
        state = step(state, PREDICTION_DT, g, drag)
    return t, p, v


class Arrival(NamedTuple):
    """Where a predicted flight comes down onto the sphere of cradle positions."""

    t: float  # [s] from the prediction's start
    p: Array  # (3,) [m] the point on the sphere
    v: Array  # (3,) [m/s] the ball's velocity there


def arrival_on_sphere(
    ball: BallState,
    radius: float,
    g: float,
    drag: float,
    *,
    lowest: float = -0.1,
    since_release: float = 0.0,
    horizon: float = 4.0,
) -> Arrival | None:
    """Where the falling ball (v_z < 0) is last on the sphere |p| = radius [m] about the origin
    of W — the only surface the cradle can be on — while still above the height `lowest` [m];
    if its path only skirts the sphere (a vertical toss touches it at the release height), where
    it passes closest. None if the ball never falls past `lowest` within `horizon` [s].

    The last crossing rather than the first: it leaves the pan the most time to get there.
    `since_release` [s]: how long the ball has been flying already; crossings within LEAVE_TIME
    of the release are the ball leaving the cradle, not coming back.
    """
    t, p, v = flight(ball, horizon, g, drag)
    f = np.linalg.norm(p, axis=1) - radius
    falling = (t + since_release >= LEAVE_TIME) & (v[:, 2] < 0.0) & (p[:, 2] >= lowest)
    if not falling.any():
        return None
    cross = np.flatnonzero(falling[:-1] & (f[:-1] * f[1:] <= 0.0) & (f[:-1] != f[1:]))
    if len(cross):
        i = int(cross[-1])
        w = f[i] / (f[i] - f[i + 1])  # linear between the samples
        return Arrival(
            float(t[i] + w * (t[i + 1] - t[i])),
            p[i] + w * (p[i + 1] - p[i]),
            v[i] + w * (v[i + 1] - v[i]),
        )
    candidates = np.flatnonzero(falling)
    i = int(candidates[np.argmin(np.abs(f[candidates]))])
    return Arrival(float(t[i]), p[i].copy(), v[i].copy())
