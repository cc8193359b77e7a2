"""A whole `cellctl run`: check the task, make sure the tracker is calibrated, run the phases,
write the report."""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from cellctl.cell.calibrate import ensure_calibration
from cellctl.cell.config import CellFile
from cellctl.cell.daemon import Faults, run_phase
from cellctl.cell.plot import plot_runs
from cellctl.cell.premotion import check_before_motion
from cellctl.outputs import draw_figure, write_json

logger = logging.getLogger("cellctl.cell")


@dataclass(frozen=True)
class RunOptions:
    duration: float | None = None  # [s] per phase; None: the task's own end
    report: Path | None = None
    run_dir: Path = Path("runs")
    progress: bool = True
    plot: Path | None = None  # the ink and the tip error of each phase
    compare_uncorrected: bool | None = None  # None: as the cell file says
    viewing: bool = False  # a viewer watches: the rigs run in real time


def run_cell(
    cell: CellFile,
    options: RunOptions,
    interrupted: threading.Event | None = None,
    *,
    faults: Faults | None = None,
) -> dict[str, Any]:
    """Run the cell (and its uncorrected twin if asked) and return the report."""
    stop = interrupted or threading.Event()
    cell.check_plot(options.plot)  # before the campaign, not after it
    options.run_dir.mkdir(parents=True, exist_ok=True)
    report: dict[str, Any] = {"cell": cell.name, "cell_file": str(cell.path)}
    if cell.arm is not None:
        report["task"] = check_before_motion(cell)
        report["calibration"] = ensure_calibration(cell, progress=options.progress)
    # A rig alone on a headless run steps its simulation as fast as the CPU allows; beside the
    # robot (which needs the cores to keep its 1 kHz) or under a viewer, in real time.
    rig_time_scale = 1.0 if cell.arm is not None or options.viewing else 0.0
    first = "calibrated" if cell.arm is not None else "run"  # the recording's name says which
    phases = [(first, True)]
    compare = (
        cell.compare_uncorrected
        if options.compare_uncorrected is None
        else options.compare_uncorrected
    )
    if compare and cell.arm is not None and cell.arm.calibration is not None:
        phases.append(("uncorrected", False))
    duration = options.duration if options.duration is not None else cell.duration
    traces = {}
    for name, use_correction in phases:
        if stop.is_set():
            break
        result = run_phase(
            cell if name == first else replace(cell, rigs={}),  # the rigs run once
            name,
            options.run_dir,
            use_correction=use_correction,
            duration=duration,
            progress=options.progress,
            interrupted=stop,
            faults=faults,
            rig_time_scale=rig_time_scale,
            keep_up=options.viewing,
        )
        traces[name] = result.trace
        figures = {"ended_by": result.ended_by, "exit_codes": result.exit_codes, **result.figures}
        if name == first:
            report.update(figures)
        else:
            report[name] = figures
    if not traces:  # stopped before the first phase (Ctrl-C while the viewer waited for a page)
        report["ended_by"] = "stopped before the cell started"
    if options.plot is not None and traces:
        title = f"{cell.name}: {cell.task.name}"
        failed = draw_figure(lambda path: plot_runs(traces, path, title), options.plot)
        if failed is None:
            report["plot"] = str(options.plot)
        else:  # a plot that cannot be written must not cost the report
            logger.error("%s", failed)
            report["plot_error"] = failed
    if options.report is not None:
        write_json(report, options.report, "--report")
    return report
