"""The ball and the cradle: when the cradle's motion holds the ball, and when a falling ball is
caught.

Held: the pouch can only push. With a_c the acceleration of the cradle's centre and n its opening
(geometry.py), the contact force per unit ball mass along n is

    N/m = (a_c + g·ẑ) · n

and the ball stays while N ≥ 0; the hoop holds it sideways. At horizontal, with the arm
decelerating at α, N/m = g − r·α: the ball leaves once α > g/r = 12.4 rad/s² (Eq. 1 of the report).

Caught: the ball's centre passes down through the hoop's plane, from the open side, within the
hoop's circle (radius 0.0508 m, §4.7), at the position and moment the crossing happens (interpolated
between steps). A crossing outside the circle is a miss by its distance from the hoop's centre.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cellctl.dynamics.juggler.geometry import CradleState
from cellctl.geometry import Array

ARM_TIME = 0.1  # [s] after the separation before a crossing can be a catch (or a miss)
FALL_LIMIT = 3.0  # [m] a ball this far below the cradle without crossing its plane is lost


def contact_force(acceleration: Array, normal: Array, g: float) -> float:
    """The pouch's push on the ball per unit mass [m/s²] along the opening (negative: it pulls,
    which it cannot: the ball leaves)."""
    a, n = acceleration, normal
    return float(a[0] * n[0] + a[1] * n[1] + (a[2] + g) * n[2])


class CatchResult(NamedTuple):
    caught: bool
    distance: float  # [m] the ball's centre from the hoop's centre in the hoop's plane
    t: float  # [s] when it crossed the plane (or was given up)
    point: Array  # (3,) [m] where, in W


class CatchDetector:
    """Watches one flight for the ball passing down through the cradle's plane.

    A crossing counts once the flight is ARM_TIME old and the ball is falling (v_z < 0): while the
    arm brakes after the release its tilting plane can sweep past the rising ball, which is not a
    landing. Back on the plane within the hoop before then, the ball has only hopped (the cradle
    stopped short under stick-slip) and is held again: `reseated`.
    """

    def __init__(self, hoop_radius: float, t_release: float) -> None:
        self.hoop_radius = hoop_radius
        self.t_release = t_release
        self.reseated = False
        self._previous: tuple[float, float, Array] | None = None  # (t, s, in-plane offset)

    def update(
        self, t: float, ball_p: Array, ball_v: Array, cradle: CradleState
    ) -> CatchResult | None:
        """The outcome once decided, else None; call every step of the flight."""
        d = ball_p - cradle.p
        s = float(d @ cradle.n)  # [m] height above the hoop's plane
        offset = d - s * cradle.n
        previous, self._previous = self._previous, (t, s, offset)
        armed = t - self.t_release >= ARM_TIME
        if not armed:
            if s <= 0.0 and float(np.linalg.norm(offset)) <= self.hoop_radius:
                self.reseated = True
            return None
        if previous is not None and previous[1] > 0.0 >= s and ball_v[2] < 0.0:
            t0, s0, off0 = previous
            w = s0 / (s0 - s)
            at = off0 + w * (offset - off0)
            distance = float(np.linalg.norm(at))
            return CatchResult(
                distance <= self.hoop_radius, distance, t0 + w * (t - t0), cradle.p + at
            )
        if s < -FALL_LIMIT:
            return CatchResult(False, float(np.linalg.norm(offset)), t, ball_p.copy())
        return None
