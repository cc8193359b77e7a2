"""The report's throw trajectory: constant-acceleration pieces (§4.3, §4.5, Appendices F-G).

Tilt, from rest at the start pose holding the ball:

1. lower      a = −a_lower   } the "S" down to θ_start at rest (1.6 rad/s², gentle enough to
2. recoil     a = +a_lower   }   keep the ball in the cradle)
3. accelerate a = +α_throw   up to the release angle at the release speed ω: θ_start = θ_r − ω²/2α
4. decelerate a = −α_release the ball leaves at once (α_release > g·sin θ_r / r; the report's
                             19 rad/s², §4.5, raised to 40 so the ball clears the hoop:
                             PlanLimits, clearance.py)
5. return     a = ∓α_return  bang-bang back to the catch pose, at rest
6. wait       hold the catch pose until after the ball is back

The report's own signal returned from the peak with a velocity step (its `thetacatch + ω·t −
α·t²` piece ends at −ω and then holds), the jolt it blamed for the arm's shaking; piece 5 here ends
at rest instead. The pan (its Fig. 17 was a ramp "for simplicity") moves on a trapezoid, starting
at the release, from the start pan to the catch pan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cellctl.planning.juggler.plan import Phase, Reference, ThrowPlan, hold, join, pad
from cellctl.planning.juggler.release import InfeasibleThrowError, ThrowGoal

SETTLE_AFTER_CATCH = 0.3  # [s] the plan holds the catch pose this long after the ball is back


@dataclass(frozen=True, kw_only=True)
class PlanLimits:
    """Accelerations and speeds the plans use [rad/s²], [rad/s], [rad/s³]."""

    lower_acceleration: float = 1.6  # §4.5: "a relatively slow acceleration of 1.6 rad/s²"
    throw_acceleration: float = 19.0  # §4.5 (Appendix G's amaxang): up to release
    # The report chose 19 rad/s² over the 12.4 minimum (§4.5). Here 40: the hoop's plane, turning
    # on with the arm, comes back onto the ball ~55 ms after the release unless the ball has
    # left the hoop's circle by then, which takes a constant brake of 18.5 rad/s² for this rig's
    # 1 m toss and forward throw (clearance.py; the report's own 0.5 m toss needed 15.4). At 19
    # the margin is 0.5 rad/s², less than the servo's shortfall (the arm brakes at ~18 on a
    # 19 reference): forward throws fall back into the pouch (docs/juggler.md has the figures).
    # The ball is gone by then, so only the torque line bounds the braking.
    release_deceleration: float = 40.0
    return_acceleration: float = (
        19.0  # back to the catch pose (the ball is gone: not limited by it)
    )
    pan_speed: float = 4.0  # [rad/s] below the line's 6.0, where the drive still has torque
    pan_acceleration: float = 25.0  # [rad/s²]
    tilt_jerk: float = 5000.0  # [rad/s³] ruckig version only
    pan_jerk: float = 500.0  # [rad/s³] ruckig version only

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value > 0.0):
                raise InfeasibleThrowError(
                    f"plan limits: {name} must be finite and > 0, got {value}"
                )


def constant_accelerations(
    q0: float, pieces: list[tuple[float, float]], dt: float
) -> tuple[Reference, list[float]]:
    """Samples every dt of the motion from rest at q0 through (duration [s], acceleration) pieces;
    also the pieces' end times."""
    total = sum(d for d, _ in pieces)
    t = np.arange(math.floor(total / dt + 1e-9) + 1) * dt
    q, v, a = np.full_like(t, q0), np.zeros_like(t), np.zeros_like(t)
    start, qs, vs, ends = 0.0, q0, 0.0, []
    for duration, acc in pieces:
        end = start + duration
        inside = (t >= start - 1e-12) & (t <= end + 1e-12)
        tau = t[inside] - start
        q[inside] = qs + vs * tau + 0.5 * acc * tau * tau
        v[inside] = vs + acc * tau
        a[inside] = acc
        qs, vs = qs + vs * duration + 0.5 * acc * duration**2, vs + acc * duration
        start = end
        ends.append(end)
    return Reference(q, v, a), ends


def bang_bang(distance: float, acceleration: float) -> list[tuple[float, float]]:
    """Rest-to-rest over `distance` [rad] at ±acceleration: two pieces."""
    if distance == 0.0:
        return []
    half = math.sqrt(abs(distance) / acceleration)
    s = math.copysign(acceleration, distance)
    return [(half, s), (half, -s)]


def trapezoid(distance: float, speed: float, acceleration: float) -> list[tuple[float, float]]:
    """Rest-to-rest over `distance` [rad], cruising at `speed` if there is room."""
    if abs(distance) <= speed * speed / acceleration:
        return bang_bang(distance, acceleration)
    ramp = speed / acceleration
    cruise = abs(distance) / speed - ramp
    s = math.copysign(acceleration, distance)
    return [(ramp, s), (cruise, 0.0), (ramp, -s)]


def plan_piecewise(
    goal: ThrowGoal,
    *,
    dt: float = 1e-3,
    limits: PlanLimits | None = None,
    start_tilt: float = math.pi / 2.0,
    start_pan: float = 0.0,
) -> ThrowPlan:
    """The report's piecewise throw for `goal`, sampled every dt [s]."""
    lim = limits or PlanLimits()
    omega, theta_r = goal.release_speed, goal.release_tilt
    theta_start = theta_r - omega * omega / (2.0 * lim.throw_acceleration)
    drop = start_tilt - theta_start
    if drop <= 0.0:
        raise InfeasibleThrowError(
            f"{goal.kind} throw: the run-up needs θ_start = {theta_start:.3f} rad, above the "
            f"start pose {start_tilt:.3f} rad"
        )
    t_lower = math.sqrt(drop / lim.lower_acceleration)
    t_throw = omega / lim.throw_acceleration
    t_brake = omega / lim.release_deceleration
    peak = theta_r + omega * omega / (2.0 * lim.release_deceleration)
    back = bang_bang(goal.catch_tilt - peak, lim.return_acceleration)
    pieces = [
        (t_lower, -lim.lower_acceleration),
        (t_lower, lim.lower_acceleration),
        (t_throw, lim.throw_acceleration),
        (t_brake, -lim.release_deceleration),
        *back,
    ]
    tilt, ends = constant_accelerations(start_tilt, pieces, dt)
    release_index = round(ends[2] / dt)
    t_release = release_index * dt
    n = round((t_release + goal.flight_time + SETTLE_AFTER_CATCH) / dt) + 1
    pan_move, _ = constant_accelerations(
        start_pan, trapezoid(goal.catch_pan - start_pan, lim.pan_speed, lim.pan_acceleration), dt
    )
    pan = pad(join([hold(start_pan, release_index), pan_move]), n)
    t_pan_end = t_release + (len(pan_move.q) - 1) * dt
    t_end = (n - 1) * dt
    phases = (
        Phase("lower", 0.0, ends[0]),
        Phase("recoil", ends[0], ends[1]),
        Phase("accelerate", ends[1], ends[2]),
        Phase("decelerate", ends[2], ends[3]),
        Phase("return", ends[3], ends[-1]),
        Phase("wait", ends[-1], t_end),
        Phase("pan", t_release, t_pan_end),
    )
    return ThrowPlan(goal, dt, pad(tilt, n), pan, release_index, phases, "piecewise")
