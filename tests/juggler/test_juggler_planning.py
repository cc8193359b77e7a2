"""Throw planning: the release a height or a landing needs, the plans' release state and
continuity, the jerk limit of the ruckig version, the feasibility check refusing a throw the
speed-torque line cannot make, and the release-angle budget of the report reproduced."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellctl.dynamics.juggler.geometry import ArmGeometry
from cellctl.dynamics.juggler.parameters import RigParameters
from cellctl.planning.juggler import (
    InfeasibleThrowError,
    PlanLimits,
    check,
    error_budget,
    forward_goal,
    plan_piecewise,
    plan_ruckig,
    vertical_goal,
)

P = RigParameters()
ARM = ArmGeometry(P.throw_radius, P.pan_offset)


def test_a_vertical_toss_releases_at_the_horizontal_at_the_speed_its_height_needs() -> None:
    goal = vertical_goal(ARM, 1.0, P.g)
    v = math.sqrt(2 * P.g * 1.0)  # Eq. 2
    assert goal.release_speed == pytest.approx(v / P.throw_radius)  # Eq. 3: 5.6 rad/s
    assert goal.release_speed == pytest.approx(5.6, abs=0.01)
    assert goal.flight_time == pytest.approx(2 * v / P.g, abs=2e-3)
    assert goal.catch_pan == pytest.approx(0.0, abs=1e-6)


def test_the_forward_catch_pans_short_of_pi_by_the_offset_angle() -> None:
    goal = forward_goal(ARM, 1.0, P.g)
    assert goal.landing == pytest.approx([-P.throw_radius, P.pan_offset, 0.0], abs=2e-3)
    expected = math.pi - 2 * math.atan(P.pan_offset / P.throw_radius)
    assert goal.catch_pan == pytest.approx(expected, abs=1e-3)  # 2.646 rad, not π
    cradle = ARM.cradle(goal.catch_pan, goal.catch_tilt).p
    assert np.linalg.norm(cradle - goal.landing) < 0.005
    at_pi = ARM.cradle(math.pi, goal.catch_tilt).p  # the report's 180° turn
    assert np.linalg.norm(at_pi - goal.landing) == pytest.approx(2 * P.pan_offset, abs=0.01)


@pytest.mark.parametrize("planner", [plan_piecewise, plan_ruckig])
def test_both_plans_reach_the_release_state_continuously(planner: object) -> None:
    goal = vertical_goal(ARM, 1.0, P.g)
    plan = planner(goal)  # type: ignore[operator]
    k = plan.release_index
    assert plan.tilt.q[k] == pytest.approx(goal.release_tilt, abs=0.01)
    assert plan.tilt.v[k] == pytest.approx(goal.release_speed, rel=0.01)
    dq = np.diff(plan.tilt.q)
    assert np.max(np.abs(dq - plan.tilt.v[:-1] * plan.dt)) < 0.03 * plan.dt * 40  # no jumps
    assert [ph.name for ph in plan.phases][:6] == [
        "lower",
        "recoil",
        "accelerate",
        "decelerate",
        "return",
        "wait",
    ]


def test_the_ruckig_plan_keeps_the_jerk_limit_the_pieces_break() -> None:
    goal = vertical_goal(ARM, 1.0, P.g)
    limits = PlanLimits()
    smooth, pieces = plan_ruckig(goal, limits=limits), plan_piecewise(goal, limits=limits)
    jerk = lambda plan: np.max(np.abs(np.diff(plan.tilt.a))) / plan.dt  # noqa: E731
    assert jerk(smooth) <= 1.01 * limits.tilt_jerk
    assert jerk(pieces) > 10 * limits.tilt_jerk  # acceleration steps


def test_a_feasible_throw_passes_and_too_high_a_throw_is_refused_naming_why() -> None:
    assert check(plan_ruckig(vertical_goal(ARM, 1.0, P.g)), P).feasible
    result = check(plan_ruckig(vertical_goal(ARM, 2.0, P.g)), P)
    assert not result.feasible
    with pytest.raises(InfeasibleThrowError, match="tilt needs more than 90% of the speed-torque"):
        result.require()


def test_a_catch_the_axes_cannot_reach_in_time_is_refused() -> None:
    slow = PlanLimits(pan_speed=1.0)
    result = check(plan_ruckig(forward_goal(ARM, 1.0, P.g), limits=slow), P)
    assert any("pan reaches its catch pose" in p for p in result.problems)


def test_the_report_error_budget_comes_from_its_rising_root() -> None:
    as_written = error_budget.tolerance(descending=False)
    low, high = as_written.degrees
    assert (low, high) == pytest.approx((-15.8, 14.8), abs=0.2)  # "about 16 %", Fig. 26
    falling = error_budget.tolerance(descending=True)
    assert falling.degrees == pytest.approx((-0.97, 0.97), abs=0.05)
    assert as_written.high > 10 * falling.high
