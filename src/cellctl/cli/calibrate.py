"""`cellctl calibrate tracker CELL.toml`: find the tracker source's pose in the robot base and a
correction of the field's distortion, from robot motions with a receiver on the tool; write the
cell's calibration file and print the residual."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any

from cellctl.calibration import METHODS
from cellctl.cell.calibrate import calibrate_cell
from cellctl.cell.config import load_cell
from cellctl.cli.outputs import check_output
from cellctl.outputs import write_json


def register(sub: Any) -> None:
    p = sub.add_parser("calibrate", help="calibrate a cell's sensors")
    csub = p.add_subparsers(dest="calibrate_command", required=True, metavar="WHAT")
    t = csub.add_parser("tracker", help="the tracker source pose X_BS and its field correction")
    t.add_argument("cell", type=Path, help="cell file, e.g. cells/fixtureless.toml")
    t.add_argument("-o", "--output", type=Path, default=None, help="instead of the cell's file")
    t.add_argument("--json", type=Path, default=None, help="write the figures as JSON")
    t.add_argument(
        "--method",
        choices=METHODS,
        default=METHODS[0],
        help="registration: touch the source housing's marks first (default); tracker: the "
        "tracker's stops alone (X_BS then off by the field's mean over the volume)",
    )
    t.set_defaults(run=_tracker)


def _tracker(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="cellctl: %(message)s")
    check_output(args.output, "--output")
    check_output(args.json, "--json")
    cell = load_cell(args.cell)
    check_output(args.output or cell.calibration, "the calibration file")
    figures = calibrate_cell(
        cell, progress=sys.stderr.isatty(), path=args.output, method=args.method
    )
    if args.json is not None:
        write_json(figures, args.json, "--json")
    print(
        f"{cell.name}: X_BS within {figures['X_BS_position_error_mm']:.2f} mm and "
        f"{figures['X_BS_angle_error_deg']:.3f} deg of the truth; distortion left "
        f"{figures['residual_rms_mm']:.3f} mm RMS on held-out stops (rigid fit alone "
        f"{figures['residual_rigid_only_rms_mm']:.3f}); {figures['motion_seconds']:.0f} s of "
        f"motion; written to {figures['file']}"
    )
    return 0
