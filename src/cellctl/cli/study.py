"""`cellctl study friction-compensation`: the dither paper's study on a simulated rig."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from cellctl.cli.outputs import check_output, check_plot
from cellctl.effects import load_axis_model
from cellctl.outputs import draw_figure, write_json
from cellctl.study.rigs import RIGS, load_rig


def register(sub: Any) -> None:
    p = sub.add_parser("study", help="studies on simulated rigs that reproduce the seed papers")
    ssub = p.add_subparsers(dest="study_command", required=True, metavar="STUDY")
    f = ssub.add_parser(
        "friction-compensation",
        help="PD, model compensator, dither and both; the dither map; the automatic tuner",
    )
    f.add_argument("--rig", choices=sorted(RIGS), default="dc-motor", help="the rig to study")
    f.add_argument("--report", type=Path, required=True, help="write the JSON report here")
    f.add_argument("--plot", type=Path, help="write the figure here (PNG)")
    f.add_argument(
        "--model",
        type=Path,
        help="an identified axis model (cellctl model diagnose --out) for the compensator, "
        "instead of identifying the rig here",
    )
    f.add_argument(
        "--quick",
        action="store_true",
        help="a coarse map (7 × 9) and one refinement round: a smoke test, not the study",
    )
    f.add_argument("--quiet", action="store_true", help="no progress bars")
    f.set_defaults(run=_friction_compensation)


def _fmt(x: float | None, digits: str) -> str:
    return "never" if x is None or not math.isfinite(x) else format(x, digits)


def _friction_compensation(args: argparse.Namespace) -> int:
    from cellctl.study.friction_study import StudyOptions, run_study

    check_output(args.report, "--report")  # before the study's 20 s, not after them
    check_plot(args.plot)
    rig = load_rig(args.rig)
    model = load_axis_model(args.model) if args.model else None
    options = StudyOptions.quick() if args.quick else StudyOptions()
    result = run_study(rig, model=model, options=options, progress=not args.quiet)
    rep = result.report
    write_json(rep, args.report, "--report")
    _print_tables(rep)
    print(f"study: {rep['seconds']['total']:.1f} s; report: {args.report}")
    if args.plot is None:
        return 0
    from cellctl.study.plot import plot_study  # the report and the tables are out first

    failed = draw_figure(lambda path: plot_study(result, path), args.plot)
    if failed is not None:
        print(f"cellctl: {failed}", file=sys.stderr)
        return 1
    return 0


def _print_tables(rep: dict[str, Any]) -> None:
    for key, table in rep["tables"].items():
        print(f"{key}: {table['what']}")
        print(
            f"  {'controller':18s} {'error %':>10s} {'rise s':>7s}   {'paper %':>8s} {'rise s':>6s}"
        )
        for row in table["rows"]:
            print(
                f"  {row['controller']:18s} {row['error_median_pct']:10.4f} "
                f"{_fmt(row['rise_time_s'], '7.3f'):>7s}   {row['paper_error_pct']:8.4f} "
                f"{row['paper_rise_time_s']:6.2f}"
            )
        agree, total = table["error_pairs_agreeing"]
        print(
            f"  error ordering: {' < '.join(table['error_ordering'])} "
            f"({agree} of {total} pairs as the paper)"
        )
    tuner = rep["tuner"]
    c, ho = tuner["choice"], tuner["held_out"]
    print(
        f"tuner: {c['amplitude']:.3g} N·m at {c['frequency_hz']:.3g} Hz, "
        f"{ho['tuned']['median_pct']:.4g} % against the hand choice's "
        f"{ho['hand']['median_pct']:.4g} % (held-out phases)"
    )
    eff = rep["map"]["effective"]
    for key, label in (("bench", "the bench"), ("ideal_amplifier", "an ideal amplifier")):
        works, well = eff[key]["works_range_hz"], eff[key]["works_well_range_hz"]
        span = "nowhere" if works is None else f"{works[0]:.3g}–{works[1]:.3g} Hz"
        print(f"dither on {label}: works {span}, works well {well[0]:.3g}–{well[1]:.3g} Hz")
