"""The catch from the measured release: where the ball will come down, and the pan/tilt that puts
the cradle there.

Just after the planned release the controller knows its own encoders, not the ball. It estimates
the arm's state at the release from the tracking error, which changes slowly where the reference
changes fast: a straight line fitted to e = q_measured − q_ref over the samples before the
release gives e and ė there, and the release state is (q_ref + e, q̇_ref + ė). The ball is
predicted from that state (ball.py, with the drag the controller assumes), its arrival on the
sphere of cradle positions found, and geometry.pose_for_point gives the pan and tilt.

This is also what solves the report's open problem: with the arm e = 0.2 m off the pan axis the
ball thrown forward lands in the plane y = e, at (−r, e, 0); turning the pan by π puts the cradle
at (−r, −e, 0), 2e away. The pose that reaches the ball is pan = π − 2·atan(e/r).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cellctl.dynamics.juggler.ball import BallState, arrival_on_sphere
from cellctl.dynamics.juggler.geometry import ArmGeometry
from cellctl.geometry import Array
from cellctl.planning.juggler.release import ball_at_release

FIT_SAMPLES = 80  # samples (80 ms) of tracking error before the release fitted by a line: the
# encoder counts average out (15 samples left a 0.6 % speed error, 2 cm of a forward landing)


class CatchEstimate(NamedTuple):
    release_tilt: float  # [rad] estimated
    release_speed: float  # [rad/s] estimated
    landing: Array  # (3,) [m] predicted arrival of the ball on the cradle sphere
    arrival_time: float  # [s] after the release
    pan: float  # [rad] catch pose
    tilt: float  # [rad]
    source: str = "encoders"  # "encoders": from the arm's release; "tracker": the ball's fit


def release_state(
    measured: Array,
    reference_q: Array,
    reference_v: Array,
    release_index: int,
    dt: float,
    *,
    lag: float = 0.0,
) -> tuple[float, float]:
    """(tilt [rad], speed [rad/s]) at `lag` [s] after the release index, from the encoder
    samples up to the release index (N ≥ 3) and the reference around it."""
    lo = max(0, release_index - FIT_SAMPLES)
    idx = np.arange(lo, release_index + 1)
    error = measured[idx] - reference_q[idx]
    t = (idx - release_index) * dt
    slope, at_release = np.polyfit(t, error, 1)
    at = release_index + lag / dt
    grid = np.arange(len(reference_q))
    q_ref = float(np.interp(at, grid, reference_q))
    v_ref = float(np.interp(at, grid, reference_v))
    return q_ref + float(at_release + slope * lag), v_ref + float(slope)


def estimate_catch(
    arm: ArmGeometry,
    tilt: float,
    speed: float,
    g: float,
    drag: float,
    *,
    pan: float = 0.0,
    lowest: float = -0.1,
) -> CatchEstimate | None:
    """The catch pose for a ball released at (tilt, speed) with the pan at rest at `pan`; None
    if the ball is not predicted back on the reachable sphere."""
    ball = ball_at_release(arm, tilt, speed, pan)
    arrival = arrival_on_sphere(ball, arm.sphere_radius, g, drag, lowest=lowest)
    if arrival is None:
        return None
    catch_pan, catch_tilt = arm.pose_for_point(arrival.p)
    return CatchEstimate(tilt, speed, arrival.p, arrival.t, catch_pan, catch_tilt)


def estimate_from_ball(
    arm: ArmGeometry,
    ball: BallState,
    since_release: float,
    g: float,
    drag: float,
    *,
    release: tuple[float, float] = (float("nan"), float("nan")),
    lowest: float = -0.1,
) -> CatchEstimate | None:
    """The catch pose for the ball in flight now, `since_release` [s] after it left (the ball
    tracker's fit, ball_fit.py); `release` the (tilt, speed) it is kept with, for the record;
    None if the ball is not predicted back on the reachable sphere. `arrival_time` is from now.
    """
    arrival = arrival_on_sphere(
        ball, arm.sphere_radius, g, drag, lowest=lowest, since_release=since_release
    )
    if arrival is None:
        return None
    catch_pan, catch_tilt = arm.pose_for_point(arrival.p)
    return CatchEstimate(*release, arrival.p, arrival.t, catch_pan, catch_tilt, "tracker")
