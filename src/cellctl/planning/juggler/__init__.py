"""Throw planning for the juggler rig: the release a height or a landing needs, the report's
piecewise trajectory, its jerk-limited (ruckig) version, and the feasibility check."""

from cellctl.planning.juggler.feasibility import Feasibility, check
from cellctl.planning.juggler.piecewise import PlanLimits, plan_piecewise
from cellctl.planning.juggler.plan import ThrowPlan
from cellctl.planning.juggler.release import (
    InfeasibleThrowError,
    ThrowGoal,
    forward_goal,
    vertical_goal,
)
from cellctl.planning.juggler.smooth import plan_ruckig

__all__ = [
    "Feasibility",
    "InfeasibleThrowError",
    "PlanLimits",
    "ThrowGoal",
    "ThrowPlan",
    "check",
    "forward_goal",
    "plan_piecewise",
    "plan_ruckig",
    "vertical_goal",
]
