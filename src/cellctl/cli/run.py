"""`cellctl run CELL.toml`: run a cell, every device its own process on Zenoh.

    cellctl run cells/fixtureless.toml --headless --report r.json
    cellctl run cells/juggler.toml --headless --throws 200 --throw forward --report r.json
    cellctl run cells/lps-drawing.toml --report r.json --plot r.png   # an in-process study cell

A cell file whose [cell] names a `study` is run in-process on a virtual clock (deterministic,
faster than real time) instead of as device processes: `lps-drawing`, the sensor-based control
comparison (`cellctl.study.lps_drawing_run`).

Exit codes: 0 the task ran to its end and no rig missed its targets; 1 the run ended otherwise
(a safety stop, a rig stopped, the duration, Ctrl-C), or a rig's `targets_met` is false, or a
study cell's target failed; 2 the cell or its task was refused before any motion.
"""

from __future__ import annotations

import argparse
import logging
import math
import signal
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tqdm import tqdm

from cellctl.cell.studies import study_of
from cellctl.cli.arguments import base_port, http_port
from cellctl.cli.outputs import check_output, check_plot
from cellctl.errors import ConfigError
from cellctl.outputs import draw_figure, write_json

if TYPE_CHECKING:
    import viser

    from cellctl.cell.config import CellFile
    from cellctl.view import FirstPage

# With --view the cell's start (the daemon's imports, three device processes importing and
# building) waits for the first page to draw itself: on two cores it took the page's CPU, and
# the arm came 0.8 s later in a running browser, 1.3 s in a fresh one (bench_viewer.py ready
# --view-wait 3 0; docs/viewer.md). The operator sees the cell from its start.
VIEW_WAIT_S = 3.0  # [s] after the server starts: how long a first page is waited for
PAGE_SETTLE_S = 1.5  # [s] after the first page connects (its 3-D view is up): its first frames


def register(sub: Any) -> None:
    p = sub.add_parser(
        "run",
        help="run a cell: devices as processes on Zenoh, recorded",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("cell", type=Path, help="cell file, e.g. cells/fixtureless.toml")
    view = p.add_mutually_exclusive_group()
    view.add_argument("--headless", action="store_true", help="no viewer (the default)")
    view.add_argument("--view", action="store_true", help="serve the live viewer in the browser")
    p.add_argument(
        "--view-port", type=http_port, default=8080, help="the viewer's HTTP port (1–65535)"
    )
    p.add_argument(
        "--view-wait",
        type=float,
        default=VIEW_WAIT_S,
        help="[s] with --view, how long the cell's start waits for a first page (0: not at all)",
    )
    p.add_argument("--duration", type=_seconds, default=None, help="[s] stop each phase after this")
    p.add_argument("--task", type=Path, default=None, help="task file instead of the cell's")
    p.add_argument("--report", type=Path, default=None, help="write the run report (JSON)")
    p.add_argument("--plot", type=Path, default=None, help="draw the ink and the tip error (PNG)")
    p.add_argument("--run-dir", type=Path, default=Path("runs"), help="recordings and logs")
    p.add_argument(
        "--port", type=base_port, default=None, help="bus base port instead of the cell's (1–65000)"
    )
    p.add_argument(
        "--compare-uncorrected",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="also run without the field correction (default: as the cell file says)",
    )
    p.add_argument("--throws", type=int, default=None, help="juggler: how many throws")
    p.add_argument(
        "--throw", choices=("vertical", "forward"), default=None, help="juggler: the throw"
    )
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=_run)


def _seconds(text: str) -> float:
    value = float(text)  # argparse names the option when this raises ValueError
    if not 0.0 < value < math.inf:
        raise argparse.ArgumentTypeError(f"{text}: a duration is a positive number of seconds")
    return value


def _run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="cellctl: %(message)s")
    check_output(args.report, "--report")
    check_plot(args.plot)  # its path and its format: the figure comes after the whole run
    check_output(args.run_dir, "--run-dir", directory=True)
    study = study_of(args.cell)
    if study is not None:
        return _run_study(args, study)
    # The viewer's server first (it imports viser alone): the page loads while the cell is read.
    served_at = time.monotonic()
    server = _serve(args.view_port) if args.view else None
    first_page = _first_page(server) if server is not None else None
    try:
        cell = _load(args)
        cell.check_plot(args.plot)
    except BaseException:
        if server is not None:
            server.stop()
        raise
    interrupted = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: interrupted.set())  # stop cleanly, robot at rest
    signal.signal(signal.SIGTERM, lambda *_: interrupted.set())
    # The viewer before the cell's run imports (calibration, the daemon: scipy's optimize and
    # linalg, ≈ 0.4 s): the page is what the operator waits for.
    viewer = _start_viewer(cell, server) if server is not None else None
    try:
        if first_page is not None:
            _hold_for_page(first_page, served_at, args.view_wait, interrupted)
        from cellctl.cell.run import RunOptions, run_cell

        options = RunOptions(
            duration=args.duration,
            report=args.report,
            run_dir=args.run_dir,
            progress=not args.no_progress and sys.stderr.isatty(),
            compare_uncorrected=args.compare_uncorrected,
            plot=args.plot,
            viewing=args.view,
        )
        report = run_cell(cell, options, interrupted)
    finally:
        if viewer is not None:
            viewer.close()
    _summary(report)
    return _exit_code(report)


def _exit_code(report: dict[str, Any]) -> int:
    """0 when the task ran to its end, no rig missed its targets (a rig without targets, the
    juggler, reports its figures alone) and the figure asked for was drawn, else 1."""
    if report.get("ended_by") != "task done" or "plot_error" in report:
        return 1
    missed = [rig for rig in RIGS if report.get(rig, {}).get("targets_met") is False]
    if missed:
        print(f"cellctl: {', '.join(missed)}: targets not met", file=sys.stderr)
        return 1
    return 0


RIGS = ("juggler", "pendulum")  # the report sections a rig's summary goes into
_PROCESS_ONLY = ("view", "duration", "task", "port", "throws", "throw", "compare_uncorrected")


def _run_study(args: argparse.Namespace, study: str) -> int:
    """The lps-drawing comparison: both runs in-process, the report and the plot."""
    from cellctl.study.lps_drawing_run import load_cell_tables, run_lps_drawing

    given = [name for name in _PROCESS_ONLY if getattr(args, name) not in (None, False)]
    if given:
        options = ", ".join(f"--{n.replace('_', '-')}" for n in given)
        raise ConfigError(f"{args.cell}: a {study} study runs in-process; {options} do not apply")
    bar = tqdm(total=100, unit="%", disable=args.no_progress or not sys.stderr.isatty())

    def progress(phase: str, fraction: float) -> None:
        bar.set_description(phase)
        bar.n = round(100 * fraction)
        bar.refresh()

    try:
        report = run_lps_drawing(
            load_cell_tables(args.cell),
            progress,
            base_dir=args.cell.resolve().parent,
            source=str(args.cell),
            traces=args.plot is not None,
        )
    finally:
        bar.close()
    traces = report.pop("traces", None)
    if args.plot is not None and traces is not None:
        from cellctl.study.lps_drawing_plot import plot_lps_drawing

        # A figure that cannot be drawn must not cost the report: it says so instead.
        failed = draw_figure(lambda path: plot_lps_drawing(traces, report, path), args.plot)
        if failed is None:
            report["plot"] = str(args.plot)
        else:
            logging.getLogger("cellctl").error("%s", failed)
            report["plot_error"] = failed
    if args.report is not None:
        write_json(report, args.report, "--report")
    print(
        f"{args.cell.stem}: model-based {report['model_based_rms_mm']:.3f} mm RMS, "
        f"sensor-based {report['sensor_based_rms_mm']:.3f} mm RMS, pen force "
        f"{report['force_rms_n']:.3f} N RMS off its set-point, Jacobian within "
        f"{100 * report['jacobian_error_max_after_1s']:.1f} % after 1 s"
    )
    met = all(report.get("targets", {}).values()) and "plot_error" not in report
    return 0 if met else 1


def _load(args: argparse.Namespace) -> CellFile:
    """The cell file with the command line's changes."""
    from cellctl.cell.config import load_cell

    cell = load_cell(args.cell)
    if args.task is not None:
        cell = cell.with_task(args.task.resolve())
    if args.port is not None:
        cell = cell.with_port(args.port)
    if args.compare_uncorrected is not None and cell.arm is None:  # it had been ignored
        flag = "--compare-uncorrected" if args.compare_uncorrected else "--no-compare-uncorrected"
        raise ConfigError(
            f"{cell.path}: {flag} is about the robot's drawing without the field correction, "
            f"and the cell has no robot (rigs: {', '.join(cell.rigs) or 'none'})"
        )
    juggler = {k: v for k, v in (("throws", args.throws), ("throw", args.throw)) if v is not None}
    if juggler:
        cell = cell.with_rig_settings("juggler", **juggler)
    return cell


def _serve(port: int) -> viser.ViserServer:
    from cellctl.view import serve

    return serve(port=port)


def _first_page(server: viser.ViserServer) -> FirstPage:
    from cellctl.view import FirstPage

    return FirstPage(server)


def _hold_for_page(
    first_page: FirstPage, served_at: float, wait_s: float, interrupted: threading.Event
) -> None:
    """The cell's start, held until the first page has drawn itself (or `wait_s` without one)."""
    log = logging.getLogger("cellctl")
    if not (wait_s > 0.0):
        return
    connected = first_page.hold(served_at, wait_s, PAGE_SETTLE_S, interrupted)
    if connected is None:
        log.info("no page within %.1f s: the cell starts", wait_s)
    else:
        log.info(
            "a page connected %.1f s after the viewer's start: the cell starts",
            connected - served_at,
        )


def _start_viewer(cell: CellFile, server: viser.ViserServer) -> Any:
    """The viewer on `server`, as one more peer of the cell's mesh, up before the first device
    starts and kept through every phase."""
    from cellctl.cli.view import motion_choices, scene_of, task_choices
    from cellctl.view import mesh_peer, start_viewer

    viewer = start_viewer(
        mesh_peer(cell.bus.host, cell.bus.port, len(cell.devices) + 1),
        cell.name,
        server=server,
        **scene_of(cell),
        tasks=task_choices(cell),
        motions=motion_choices(cell),
    )
    logging.getLogger("cellctl").info("viewer at %s", viewer.url)
    return viewer


def _summary(report: dict[str, Any]) -> None:
    def line(name: str, figures: dict[str, Any]) -> str:
        rms, peak = figures.get("tip_error_rms_mm"), figures.get("tip_error_max_mm")
        drawn = (
            "no pen-down samples"
            if rms is None
            else f"tip error {rms:.3f} mm RMS, {peak:.3f} mm max"
        )
        ended, recording = figures.get("ended_by"), figures.get("recording")
        return f"{name}: {drawn}; ended by {ended}; recording {recording}"

    if "tip_error_rms_mm" in report:
        print(line(report["cell"], report))
    else:
        ended, recording = report.get("ended_by"), report.get("recording")
        print(f"{report['cell']}: ended by {ended}; recording {recording}")
    for name in ("uncorrected",):
        if name in report:
            print(line(f"{report['cell']} ({name})", report[name]))
    for rig in RIGS:
        if rig in report:
            print(f"{rig}: {_rig_line(report[rig])}")


def _rig_line(section: dict[str, Any]) -> str:
    """The rig's headline figures: its top-level numbers and flags."""
    shown = {k: v for k, v in section.items() if isinstance(v, bool | int | float | str)}
    return ", ".join(
        f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in shown.items()
    )
