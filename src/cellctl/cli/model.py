"""`cellctl model diagnose`: the discrepancy workflow on measured runs (shared/plant-model.md)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from cellctl.cli.outputs import check_output
from cellctl.effects import load_axis_model
from cellctl.errors import ConfigError
from cellctl.identify.diagnose import DiagnoseOptions, RunsTooShortError, diagnose
from cellctl.identify.recorded import run_from_recording
from cellctl.identify.runs import load_run

# The diagnosis's options that this command sets, by their DiagnoseOptions names: a refusal of
# runs too short for the blocks names these.
OPTION_OF = {"block_s": "--block", "window_s": "--window"}


def register(sub: Any) -> None:
    p = sub.add_parser("model", help="axis models and the discrepancy workflow")
    msub = p.add_subparsers(dest="model_command", required=True, metavar="ACTION")
    d = msub.add_parser(
        "diagnose",
        help="find where a model and measurements part, name the missing effect, fix the model",
    )
    d.add_argument("model", type=Path, help="axis model TOML (plant-model.md)")
    d.add_argument("runs", type=Path, nargs="*", help="measured runs, CSV (plant-model.md)")
    d.add_argument(
        "--recording", type=Path, action="append", default=[], help="a cell recording (MCAP)"
    )
    d.add_argument(
        "--axis", help="with --recording: DEVICE.jN, e.g. robot.j1 (command tau, encoder q)"
    )
    d.add_argument("--json", type=Path, required=True, help="write the report here")
    d.add_argument("--out", type=Path, help="write the corrected model here")
    d.add_argument("--plot", type=Path, help="write the diagnosis picture here (PNG)")
    d.add_argument("--window", type=float, default=0.2, help="multiple-shooting window [s]")
    d.add_argument("--block", type=float, default=1.0, help="fit/select/test block length [s]")
    d.set_defaults(run=_diagnose)


def _diagnose(args: argparse.Namespace) -> int:
    outputs = {"--json": args.json, "--out": args.out, "--plot": args.plot}
    for option, path in outputs.items():
        check_output(path, option)
    model = load_axis_model(args.model)
    runs = [load_run(p, model.input, model.coordinate) for p in args.runs]
    if args.recording and not args.axis:
        raise ConfigError("--recording needs --axis DEVICE.jN")
    runs += [run_from_recording(p, args.axis) for p in args.recording]
    if not runs:
        raise ConfigError("no runs: give RUN.csv files or --recording FILE.mcap --axis DEVICE.jN")
    options = DiagnoseOptions(window_s=args.window, block_s=args.block, progress=True)
    start = time.perf_counter()
    try:
        diagnosis = diagnose(model, runs, options)
    except RunsTooShortError as short:
        shorter = " or ".join(OPTION_OF[name] for name in short.shorter)
        raise short.with_remedy(f"longer runs, or a shorter {shorter}") from None
    report = diagnosis.report() | {
        "model": str(args.model),
        "runs": [str(p) for p in args.runs] + [f"{p}:{args.axis}" for p in args.recording],
        "samples": sum(len(r) for r in runs),
        "seconds": time.perf_counter() - start,
    }
    for path in outputs.values():
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
    # allow_nan=False: the contract's JSON is strict; a NaN here is a bug to surface, not write
    args.json.write_text(json.dumps(report, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    if args.out:
        diagnosis.corrected.save(args.out)
    if args.plot:
        from cellctl.identify.plot import plot_diagnosis

        plot_diagnosis(diagnosis, runs, str(args.plot), options)
    print(f"{model.name}: {report['verdict']}")
    for n in diagnosis.named:
        params = ", ".join(f"{k} = {v:.6g}" for k, v in n["params"].items())
        print(f"  named {n['kind']}: {params}")
    if diagnosis.dropped:
        print(f"  dropped: {', '.join(diagnosis.dropped)}")
    print(f"  gap {diagnosis.gap_before:.4g} → {diagnosis.gap_after:.4g} ({diagnosis.metric})")
    for d in diagnosis.disagreement:
        print(f"  disagreement: {d.share:.0%} in {d.variable} ∈ [{d.low:.4g}, {d.high:.4g}]")
    print(f"  {report['samples']:,} samples in {report['seconds']:.1f} s; report: {args.json}")
    return 0
