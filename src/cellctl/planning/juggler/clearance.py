"""Does the ball clear the cradle after the release? The deceleration the brake must keep.

After the separation the ball flies on the tangent of the cradle's circle while the arm keeps
turning, braking at α. In the arm's plane, with φ = θ − θ_r the angle turned since the release
at speed ω and t the time since, the ball's height above the hoop's plane and its offset from
the hoop's centre within the plane are, to leading order,

    s(t) ≈ (r·α − g·sin θ_r)·t²/2 − r·ω³·t³/3        offset(t) ≈ r·ω²·t²/2

The first term is the brake pulling the pouch away from the ball; the second is the hoop's
plane turning with the arm (its outer rim rises onto a ball drifting outward): the plane comes
back onto the ball at t ≈ 1.5·(r·α − g·sin θ_r)/(r·ω³), whatever the brake's duration, unless
by then the ball has left the hoop's circle (offset > hoop radius). So what clears the ball is
how hard the arm brakes in the first ~70 ms, not how long; `clearing_deceleration` finds the
least constant α for which it does, from the exact geometry (a point ball, as the rig's model).
"""

from __future__ import annotations

import math

import numpy as np

from cellctl.errors import ConfigError


def clears(
    radius: float,
    hoop_radius: float,
    speed: float,
    release_tilt: float,
    deceleration: float,
    *,
    g: float = 9.81,
    dt: float = 1e-4,
) -> bool:
    """Whether a ball released at `release_tilt` [rad] and `speed` [rad/s] leaves the hoop's
    circle before the hoop's plane comes back onto it, the arm braking at `deceleration`
    [rad/s²] (constant, until it stops)."""
    r, w, a, th0 = radius, speed, deceleration, release_tilt
    p0 = np.array([r * math.sin(th0), -r * math.cos(th0)])  # (x, z) in the arm's plane
    v0 = r * w * np.array([math.cos(th0), math.sin(th0)])
    t = np.arange(dt, 1.0, dt)
    t = t[w - a * t > 0.0]  # while the arm still turns forward
    th = th0 + w * t - 0.5 * a * t * t
    ball = p0 + np.outer(t, v0) + np.outer(0.5 * t * t, [0.0, -g])
    d = ball - np.column_stack([r * np.sin(th), -r * np.cos(th)])
    s = d[:, 0] * np.cos(th) + d[:, 1] * np.sin(th)  # above the hoop's plane
    offset = np.abs(d[:, 0] * np.sin(th) - d[:, 1] * np.cos(th))
    out = np.flatnonzero(offset > hoop_radius)
    back = np.flatnonzero(s <= 0.0)
    if len(back) == 0:
        return True
    return bool(len(out) and out[0] < back[0])


def clearing_deceleration(
    radius: float,
    hoop_radius: float,
    speed: float,
    release_tilt: float,
    g: float = 9.81,
    *,
    resolution: float = 0.1,
) -> float:
    """[rad/s²] the least constant deceleration (to `resolution`) with which the ball clears."""
    low = g * math.sin(release_tilt) / radius  # below this the ball does not even separate
    if not (radius > 0.0 and hoop_radius > 0.0 and speed > 0.0):
        raise ConfigError("clearing deceleration: radius, hoop radius and speed must be > 0")
    a = low + resolution
    while not clears(radius, hoop_radius, speed, release_tilt, a, g=g):
        a += resolution
        if a > 20.0 * low + 100.0:
            raise ConfigError(f"clearing deceleration: none found for ω = {speed} rad/s")
    return a
