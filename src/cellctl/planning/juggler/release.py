"""Where and how fast the arm must let the ball go, and where the ball comes down.

Vertical toss (§4.3 of the report): release at the horizontal (tilt π/2), the cradle moving
straight up at v = √(2·g·h) (Eq. 2), so the arm's speed is ω = v / r (Eq. 3); the ball returns
to the release point after 2·v/g.

Forward throw (§1, §4.5: "launch the ball forward, approximately twice the throwing radius, and
pan around to catch it on the other side"): release past the horizontal at tilt π/2 + β, the
ball flying back over the pan axis in the arm's plane y = e, to land at the mirror point
(x = −r, y = e, z = 0) after a chosen flight time T. Given T the two ballistic equations fix v and
β (solved below by fixed-point iteration on β). The cradle reaches that point with the pan at
π − 2·atan(e/r), not π: that is the report's open problem ("an offset of about 0.2 m when the pan
axis rotated 180 degrees"), solved by geometry.pose_for_point.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cellctl.dynamics.juggler.ball import BallState, arrival_on_sphere
from cellctl.dynamics.juggler.geometry import ArmGeometry
from cellctl.errors import CellctlError

KINDS = ("vertical", "forward")


class InfeasibleThrowError(CellctlError):
    """A throw that the rig cannot make (or must not try): refused before any motion."""


class ThrowGoal(NamedTuple):
    """The release and the catch a throw plan must produce."""

    kind: str  # "vertical" or "forward"
    release_tilt: float  # [rad]
    release_speed: float  # [rad/s] tilt speed at release
    flight_time: float  # [s] release to the catch
    landing: np.ndarray  # (3,) [m] where the ball meets the cradle sphere, in W
    catch_pan: float  # [rad]
    catch_tilt: float  # [rad]


def ball_at_release(arm: ArmGeometry, tilt: float, speed: float, pan: float = 0.0) -> BallState:
    """The ball leaving the cradle at tilt [rad], tilt speed [rad/s], pan [rad] at rest."""
    c = arm.cradle(pan, tilt, 0.0, speed)
    return BallState(c.p, c.v)


def _goal(
    kind: str, arm: ArmGeometry, tilt: float, speed: float, *, g: float, drag: float
) -> ThrowGoal:
    ball = ball_at_release(arm, tilt, speed)
    arrival = arrival_on_sphere(ball, arm.sphere_radius, g, drag)
    if arrival is None:
        raise InfeasibleThrowError(f"{kind} throw: the ball never comes back down to the cradle")
    pan, catch_tilt = arm.pose_for_point(arrival.p)
    return ThrowGoal(kind, tilt, speed, arrival.t, arrival.p, pan, catch_tilt)


def vertical_goal(arm: ArmGeometry, height: float, g: float, drag: float = 0.0) -> ThrowGoal:
    """The vertical toss to `height` [m] above the release point."""
    if not (math.isfinite(height) and height > 0.0):
        raise InfeasibleThrowError(f"vertical throw: height must be > 0 m, got {height}")
    speed = math.sqrt(2.0 * g * height) / arm.radius  # Eqs. 2-3
    return _goal("vertical", arm, math.pi / 2.0, speed, g=g, drag=drag)


def forward_goal(arm: ArmGeometry, flight_time: float, g: float, drag: float = 0.0) -> ThrowGoal:
    """The forward throw landing at the mirror point (−r, e, 0) after `flight_time` [s]
    (drag-free ballistics fix the release; with drag the landing it gives is where the predicted
    flight actually meets the sphere)."""
    r, T = arm.radius, flight_time
    if not (math.isfinite(T) and T > 0.0):
        raise InfeasibleThrowError(f"forward throw: flight_time must be > 0 s, got {T}")
    # Released at angle β past vertical from (r·cos β, r·sin β): v·sin β = r·(1 + cos β)/T
    # (back over the axis to x = −r) and v·cos β = (g·T²/2 − r·sin β)/T (down to z = 0).
    beta = 0.3
    for _ in range(60):
        horizontal = r * (1.0 + math.cos(beta))
        vertical = g * T * T / 2.0 - r * math.sin(beta)
        if vertical <= 0.0:
            raise InfeasibleThrowError(
                f"forward throw: a {T} s flight is too short to land at z = 0"
            )
        beta = math.atan2(horizontal, vertical)
    speed = math.hypot(r * (1.0 + math.cos(beta)), g * T * T / 2.0 - r * math.sin(beta)) / T
    return _goal("forward", arm, math.pi / 2.0 + beta, speed / r, g=g, drag=drag)
