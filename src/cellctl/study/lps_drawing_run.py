"""The LPS drawing study's entry points: `run_lps_drawing(config)`, which `cellctl run` calls for a
cell file whose [cell] says `study = "lps-drawing"`, and the same run as a module command:

    cellctl run cells/lps-drawing.toml --report R.json --plot F.png
    python -m cellctl.study.lps_drawing_run cells/lps-drawing.toml --report R.json --plot F.png

Both run in this process on a virtual clock (deterministic, faster than real time), not as device
processes on Zenoh.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cellctl.errors import ConfigError
from cellctl.robots import ROBOTS_DIR
from cellctl.study.lps_drawing import Progress, run_setup
from cellctl.study.lps_drawing_config import parse_lps_drawing
from cellctl.tomlfile import read_toml

CELLS_DIR = ROBOTS_DIR.parent / "cells"  # the repository's cells/ folder


def run_lps_drawing(
    config: Mapping[str, Any],
    progress: Progress | None = None,
    *,
    base_dir: Path | None = None,
    source: str = "cells/lps-drawing.toml",
    traces: bool = False,
) -> dict[str, Any]:
    """Both runs of the cell file's parsed tables; the JSON-ready report.

    `base_dir` resolves the task path (default: the repository's cells/). With `traces`, the
    report also carries the two runs' time series under "traces" (numpy arrays, not JSON).
    """
    setup = parse_lps_drawing(config, source=source, base_dir=base_dir or CELLS_DIR)
    result = run_setup(setup, progress)
    report: dict[str, Any] = dict(result["report"])
    report["config"] = source
    if traces:
        report["traces"] = {"model": result["model"], "sensor": result["sensor"]}
    return report


def load_cell_tables(path: Path) -> dict[str, Any]:
    return read_toml(path, "cell file")[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cell", type=Path, help="the cell file, e.g. cells/lps-drawing.toml")
    parser.add_argument("--report", type=Path, help="write the report JSON here")
    parser.add_argument("--plot", type=Path, help="write the figure (PNG) here")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = parser.parse_args(argv)

    def progress(phase: str, fraction: float) -> None:
        print(f"\r{phase}: {100 * fraction:5.1f} %", end="", file=sys.stderr, flush=True)

    try:
        report = run_lps_drawing(
            load_cell_tables(args.cell),
            None if args.quiet else progress,
            base_dir=args.cell.resolve().parent,
            source=str(args.cell),
            traces=args.plot is not None,
        )
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        print(file=sys.stderr)
    traces = report.pop("traces", None)
    if args.plot is not None and traces is not None:
        from cellctl.study.lps_drawing_plot import plot_lps_drawing

        plot_lps_drawing(traces, report, args.plot)
    text = json.dumps(report, indent=2)
    if args.report is not None:
        args.report.write_text(text + "\n", encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
