"""`cellctl view [CELL.toml]`: the cell in the browser, live over Zenoh or from a recording.

    cellctl view cells/fixtureless.toml                 # attach to the running cell
    cellctl view --replay runs/fixtureless-calibrated.mcap --port 8081

Live, the viewer joins the cell's mesh as one more peer connecting to every endpoint (the
daemon's `port` and each device's `port + i`; Zenoh peers do not route for each other) and
serves http://localhost:8080. It can start before the cell, and outlives its phases.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from cellctl.bus.config import BusConfig
from cellctl.bus.shutdown import stop_on_signals
from cellctl.cell.config import CellFile, load_cell
from cellctl.cell.studies import study_of
from cellctl.cli.arguments import base_port, http_port
from cellctl.errors import ConfigError
from cellctl.robots import ROBOTS_DIR

# The repository's cell, wherever the command is run from (a relative path failed elsewhere).
DEFAULT_CELL = ROBOTS_DIR.parent / "cells" / "fixtureless.toml"


def register(sub: Any) -> None:
    p = sub.add_parser(
        "view",
        help="the cell in the browser: live over the bus, or a recording (--replay)",
        description=(__doc__ or "").split("\n\n")[0],
    )
    p.add_argument(
        "cell", type=Path, nargs="?", default=DEFAULT_CELL, help="default cells/fixtureless.toml"
    )
    p.add_argument(
        "--port",
        type=http_port,
        default=None,
        help="the page's HTTP port (8080); one in use is refused, not moved",
    )
    p.add_argument(
        "--host", default=None, help="address to serve on (127.0.0.1; 0.0.0.0: every interface)"
    )
    p.add_argument("--replay", type=Path, default=None, metavar="FILE.mcap", help="a recording")
    p.add_argument(
        "--bus-port", type=base_port, default=None, help="the cell's bus base port (1–65000)"
    )
    p.add_argument("--task", type=Path, default=None, help="the task file drawn (default: cell's)")
    p.add_argument("--paused", action="store_true", help="replay: start paused at the beginning")
    p.set_defaults(run=_run)


def mesh_endpoints(cell: CellFile) -> BusConfig:
    """A peer connecting to every process of the cell's mesh (or a client of its router)."""
    from cellctl.view import mesh_peer

    plan = cell.bus
    if plan.mode == "client":
        return BusConfig(mode="client", connect=plan.connect)
    return mesh_peer(plan.host, plan.port, len(cell.devices) + 1)  # the daemon and each device


def scene_of(cell: CellFile, task: Path | None = None) -> dict[str, Any]:
    """What the viewer draws of `cell`: the robot cell's arm, frames and task (`task` instead
    of the cell's when given), or only the rigs when it has no robot."""
    if cell.arm is None:
        return {"draw_arm": False}
    return {
        "robot": cell.robot,
        "X_BW": cell.X_BW,
        "X_BS": cell.X_BS,
        "task": task if task is not None else cell.task,
    }


def task_choices(cell: CellFile) -> dict[str, Path]:
    """The tasks an operator may choose in a live viewer: the cell's own first, then every task
    file beside it."""
    if cell.arm is None:
        return {}
    choices = {cell.task.stem: cell.task}
    for path in sorted(cell.task.parent.glob("*.toml")):
        choices.setdefault(path.stem, path)
    return choices


def motion_choices(cell: CellFile) -> dict[str, dict[str, Any]]:
    """The palette programs an operator may choose in a live viewer: the cell's own, and each
    other kind at the cell's speed, extent and turning (a still palette does not turn)."""
    if cell.arm is None:
        return {}
    own = dict(cell.tables["plotter"].get("motion", {}))
    kind = str(own.get("kind", "line"))
    choices = {f"{kind} (the cell's)": own}
    for other, label in (("line", "line"), ("arc", "arc"), ("walk", "moved by hand")):
        if other != kind:
            choices[label] = {**own, "kind": other}
    choices["still"] = {"kind": "still"}
    return choices


def _run(args: argparse.Namespace) -> int:
    from cellctl.view import Viewer, start_replay, start_viewer  # viser: only when viewing

    logging.basicConfig(level=logging.INFO, format="cellctl: %(message)s")
    if study_of(args.cell) is not None:  # its tables are not a cell of devices'
        raise ConfigError(
            f"{args.cell}: a study cell runs in-process on a virtual clock (`cellctl run "
            f"{args.cell} --plot F.png` draws it): there is nothing live to view"
        )
    cell = load_cell(args.cell)
    if args.bus_port is not None:
        cell = cell.with_port(args.bus_port)
    scene = scene_of(cell, args.task)
    served = {k: v for k, v in (("port", args.port), ("host", args.host)) if v is not None}
    viewer: Viewer
    if args.replay is not None:
        viewer = start_replay(
            args.replay,
            **served,
            **scene,
            playing=not args.paused,
        )
    else:
        viewer = start_viewer(
            mesh_endpoints(cell),
            cell.name,
            **served,
            **scene,
            tasks=task_choices(cell),
            motions=motion_choices(cell),
        )
    with viewer, stop_on_signals() as stop:
        print(f"cellctl view: {viewer.url} (Ctrl-C to stop)", flush=True)
        while not stop.wait(0.5):  # a timed wait: the signal handler runs between waits
            pass
    return 0
