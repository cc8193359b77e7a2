"""The juggler campaign's figures: catch rate and landing error over N throws.

    python -m cellctl.bench.juggler_campaign [--throws 200] [--throw vertical|forward]
        [--seed 0] [--no-perturbations] [--planner ruckig|piecewise] [--no-ball-sensor]
        [--json REPORT.json]

In process, deterministic for the seed, faster than real time (prints the wall time and the
simulated time). The targets (issue 7): catch_rate ≥ 0.98 over 200 throws with the
perturbations on, vertical and forward. `--no-ball-sensor`: the catch aimed from the arm's
encoders alone (the ball tracker off), to measure both.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from pathlib import Path

from cellctl.control.juggler.campaign import PLANNERS, Campaign, CampaignConfig
from cellctl.planning.juggler.release import KINDS

TARGET = 0.98


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cellctl.bench.juggler_campaign")
    parser.add_argument("--throws", type=int, default=200)
    parser.add_argument("--throw", choices=KINDS, default="vertical")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-perturbations", action="store_true")
    parser.add_argument("--planner", choices=PLANNERS, default="ruckig")
    parser.add_argument(
        "--no-ball-sensor", action="store_true", help="aim the catch from the encoders only"
    )
    parser.add_argument("--json", type=Path, default=None, help="write the report section")
    args = parser.parse_args(argv)
    config = CampaignConfig(
        throws=args.throws,
        throw=args.throw,
        seed=args.seed,
        perturbations=not args.no_perturbations,
        planner=args.planner,
        ball_sensor=not args.no_ball_sensor,
    )
    start = time.perf_counter()
    campaign = Campaign(config)
    report = campaign.run()
    wall = time.perf_counter() - start
    err = report["landing_error_m"]
    print(
        f"{args.throw} x{report['throws']} ({args.planner}, perturbations "
        f"{'off' if args.no_perturbations else 'on'}, ball sensor "
        f"{'off' if args.no_ball_sensor else 'on'}, seed {args.seed}): catch_rate "
        f"{report['catch_rate']:.3f} ({report['caught']}/{report['throws']}); landing error "
        f"mean {err['mean']:.4f} m, p95 {err['p95']:.4f} m, max {err['max']:.4f} m"
    )
    print(
        f"simulated {campaign.rig.t:.1f} s in {wall:.1f} s wall "
        f"({campaign.rig.t / wall:.1f}x real time); target catch_rate ≥ {TARGET}: "
        f"{'met' if report['catch_rate'] >= TARGET else 'NOT met'}"
    )
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
