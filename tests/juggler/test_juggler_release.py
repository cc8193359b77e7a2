"""The brake after the release: the least deceleration that lets the ball clear the hoop (the
report's 19 rad/s² is enough for its own 0.5 m toss, not with a margin for this rig's throws),
seen in the simulation too; and the tilt's own 12.8 rad/s maximum speed refusing a throw."""

from __future__ import annotations

import math

import pytest

from cellctl.control.juggler.campaign import Campaign, CampaignConfig
from cellctl.control.juggler.thrower import ControllerSettings
from cellctl.dynamics.juggler.geometry import ArmGeometry
from cellctl.dynamics.juggler.parameters import RigParameters
from cellctl.planning.juggler import PlanLimits, check, forward_goal, plan_ruckig, vertical_goal
from cellctl.planning.juggler.clearance import clearing_deceleration

P = RigParameters()
ARM = ArmGeometry(P.throw_radius, P.pan_offset)


def test_the_brake_that_clears_the_ball_depends_on_the_release_speed() -> None:
    r, hoop = P.throw_radius, P.cradle_radius
    v, f = vertical_goal(ARM, 1.0, P.g), forward_goal(ARM, 1.0, P.g)
    for goal in (v, f):  # this rig's throws: 19 clears by half a rad/s² at most
        need = clearing_deceleration(r, hoop, goal.release_speed, goal.release_tilt, P.g)
        assert 18.3 < need < 18.7
    report_toss = math.sqrt(2 * 9.8 * 0.5) / 0.74  # cpath2.m: h = 0.5 m, its 0.74 m arm
    assert clearing_deceleration(r, hoop, report_toss, math.pi / 2, P.g) < 16.0


@pytest.mark.parametrize(("deceleration", "caught"), [(19.0, False), (40.0, True)])
def test_braking_at_19_the_forward_throw_falls_back_into_the_cradle(
    deceleration: float, caught: bool
) -> None:
    settings = ControllerSettings(limits=PlanLimits(release_deceleration=deceleration))
    config = CampaignConfig(throws=1, throw="forward", perturbations=False, ball_sensor=False)
    report = Campaign(config, settings=settings).run()
    assert report["outcomes"][0]["caught"] is caught


def test_a_throw_past_the_tilts_maximum_speed_is_refused_naming_it() -> None:
    plan = plan_ruckig(vertical_goal(ARM, 1.0, P.g))  # 5.6 rad/s at the release
    slow = RigParameters(tilt_max_speed=5.0)  # the line alone would allow it
    problems = check(plan, slow).problems
    assert problems and all("above its 5.0 rad/s maximum" in p for p in problems)
    high = check(plan_ruckig(vertical_goal(ARM, 5.5, P.g)), P).problems
    assert any("tilt speed reaches 13.15 rad/s, above its 12.8 rad/s maximum" in p for p in high)
