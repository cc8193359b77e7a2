"""The throw with jerk-limited pieces (ruckig), without the acceleration steps the report blamed
for the arm's shaking (§4.5: "such demands for torque ... would cause the system to shake").

Tilt, three offline ruckig trajectories:

1. lower + recoil: rest at the start pose → rest at θ_start, within the gentle lowering limit;
2. throw: rest at θ_start → (θ_r, ω, −g·sin θ_r / r) — it arrives at the release angle and speed
   with the deceleration at which the pouch's push is exactly zero, so the ball leaves there;
   θ_start is lowered until ruckig needs no dip below it (its jerk ramps take room);
3. brake + return: the release state → rest at the catch pose, within the release deceleration.

Pan: rest → rest at the catch pan, starting at the release.
"""

from __future__ import annotations

import math

import numpy as np
import ruckig

from cellctl.planning.juggler.piecewise import SETTLE_AFTER_CATCH, PlanLimits
from cellctl.planning.juggler.plan import Phase, Reference, ThrowPlan, hold, join, pad
from cellctl.planning.juggler.release import InfeasibleThrowError, ThrowGoal

V_LIMIT = 50.0  # [rad/s] ruckig needs a speed bound; the feasibility check applies the real one


def trajectory(
    start: tuple[float, float, float],
    target: tuple[float, float, float],
    *,
    v_max: float,
    a_max: float,
    j_max: float,
    what: str,
) -> ruckig.Trajectory:
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = ([x] for x in start)
    inp.target_position, inp.target_velocity, inp.target_acceleration = ([x] for x in target)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v_max], [a_max], [j_max]
    trajectory = ruckig.Trajectory(1)
    try:
        result = ruckig.Ruckig(1).calculate(inp, trajectory)
    except ruckig.RuckigError as error:
        raise InfeasibleThrowError(f"ruckig could not plan the {what}: {error}") from None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise InfeasibleThrowError(f"ruckig could not plan the {what}: {result}")
    return trajectory


def sample(pieces: list[ruckig.Trajectory], dt: float, n: int | None = None) -> Reference:
    """The trajectories one after another in continuous time, sampled at k·dt (so no sample
    time is squeezed at a junction), n samples (default: to the end), the last state held."""
    starts = np.cumsum([0.0] + [p.duration for p in pieces])
    if n is None:
        n = math.floor(starts[-1] / dt + 1e-9) + 1
    q, v, a = np.empty(n), np.empty(n), np.empty(n)
    k = 0
    for i in range(n):
        t = i * dt
        while k < len(pieces) - 1 and t >= starts[k + 1]:
            k += 1
        (q[i],), (v[i],), (a[i],) = pieces[k].at_time(min(t - starts[k], pieces[k].duration))
    return Reference(q, v, a)


def plan_ruckig(
    goal: ThrowGoal,
    *,
    dt: float = 1e-3,
    limits: PlanLimits | None = None,
    start_tilt: float = math.pi / 2.0,
    start_pan: float = 0.0,
    g: float = 9.81,
    radius: float = 0.7908,
) -> ThrowPlan:
    """The jerk-limited throw for `goal`, sampled every dt [s]; `radius` [m] the throwing radius
    (for the release deceleration g·sin θ_r / r)."""
    lim = limits or PlanLimits()
    omega, theta_r = goal.release_speed, goal.release_tilt
    a_release = -g * math.sin(theta_r) / radius
    theta_start = theta_r - omega * omega / (2.0 * lim.throw_acceleration)
    for _ in range(8):  # lower θ_start until the throw needs no dip below it
        throw = trajectory(
            (theta_start, 0.0, 0.0),
            (theta_r, omega, a_release),
            v_max=V_LIMIT,
            a_max=lim.throw_acceleration,
            j_max=lim.tilt_jerk,
            what="throw",
        )
        lowest = throw.position_extrema[0].min
        if lowest >= theta_start - 1e-6:
            break
        theta_start -= (theta_start - lowest) + 1e-3
    if theta_start >= start_tilt:
        raise InfeasibleThrowError(
            f"{goal.kind} throw: run-up start {theta_start:.3f} rad is above the start pose"
        )
    lower = trajectory(
        (start_tilt, 0.0, 0.0),
        (theta_start, 0.0, 0.0),
        v_max=V_LIMIT,
        a_max=lim.lower_acceleration,
        j_max=lim.tilt_jerk,
        what="lowering",
    )
    brake = trajectory(
        (theta_r, omega, a_release),
        (goal.catch_tilt, 0.0, 0.0),
        v_max=V_LIMIT,
        a_max=lim.release_deceleration,
        j_max=lim.tilt_jerk,
        what="brake and return",
    )
    t_release = lower.duration + throw.duration
    release_index = round(t_release / dt)
    n = round((t_release + goal.flight_time + SETTLE_AFTER_CATCH) / dt) + 1
    tilt = sample([lower, throw, brake], dt, n)
    pan_move = trajectory(
        (start_pan, 0.0, 0.0),
        (goal.catch_pan, 0.0, 0.0),
        v_max=lim.pan_speed,
        a_max=lim.pan_acceleration,
        j_max=lim.pan_jerk,
        what="pan",
    )
    pan = pad(join([hold(start_pan, release_index), sample([pan_move], dt)]), n)
    t_lower, t_throw = lower.duration, lower.duration + throw.duration
    t_back = t_throw + brake.duration
    phases = (
        Phase("lower", 0.0, t_lower / 2.0),
        Phase("recoil", t_lower / 2.0, t_lower),
        Phase("accelerate", t_lower, t_throw),
        Phase("decelerate", t_throw, t_throw + omega / lim.release_deceleration),
        Phase("return", t_throw + omega / lim.release_deceleration, t_back),
        Phase("wait", t_back, (n - 1) * dt),
        Phase("pan", t_release, t_release + pan_move.duration),
    )
    return ThrowPlan(goal, dt, tilt, pan, release_index, phases, "ruckig")
