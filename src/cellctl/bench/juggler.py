"""How long a juggler throw takes to plan and check (target: ≤ 50 ms).

    python -m cellctl.bench.juggler [--repeats N]

For each throw (vertical 1 m, forward with a 1 s flight) and planner (the report's pieces,
ruckig): the goal from the height or landing, the plan sampled at 1 ms, the feasibility check —
timed together, N times; prints the median and p90 in ms.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence

import numpy as np

from cellctl.dynamics.juggler.geometry import ArmGeometry
from cellctl.dynamics.juggler.parameters import RigParameters
from cellctl.planning.juggler import check, forward_goal, plan_piecewise, plan_ruckig
from cellctl.planning.juggler.plan import ThrowPlan
from cellctl.planning.juggler.release import ThrowGoal

TARGET_MS = 50.0


def time_plan_and_check(
    goal: Callable[[], ThrowGoal],
    planner: Callable[[ThrowGoal], ThrowPlan],
    params: RigParameters,
    repeats: int,
) -> np.ndarray:
    """[ms] per plan + check, `repeats` times."""
    out = np.empty(repeats)
    for i in range(repeats):
        t = time.perf_counter()
        check(planner(goal()), params)
        out[i] = (time.perf_counter() - t) * 1e3
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cellctl.bench.juggler")
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args(argv)
    p = RigParameters()
    arm = ArmGeometry(p.throw_radius, p.pan_offset)
    from cellctl.planning.juggler import vertical_goal

    throws: dict[str, Callable[[], ThrowGoal]] = {
        "vertical 1 m": lambda: vertical_goal(arm, 1.0, p.g),
        "forward 1 s": lambda: forward_goal(arm, 1.0, p.g),
    }
    planners: dict[str, Callable[[ThrowGoal], ThrowPlan]] = {
        "piecewise": plan_piecewise,
        "ruckig": lambda g: plan_ruckig(g, g=p.g, radius=p.throw_radius),
    }
    worst = 0.0
    print(f"{'throw':<14}{'planner':<11}{'median ms':>10}{'p90 ms':>9}")
    for name, goal in throws.items():
        for pname, planner in planners.items():
            ms = time_plan_and_check(goal, planner, p, args.repeats)
            p90 = float(np.percentile(ms, 90))
            worst = max(worst, p90)
            print(f"{name:<14}{pname:<11}{np.median(ms):>10.2f}{p90:>9.2f}")
    print(
        f"worst p90 {worst:.2f} ms against the {TARGET_MS:.0f} ms target: "
        f"{'met' if worst <= TARGET_MS else 'NOT met'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
