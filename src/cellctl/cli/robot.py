"""`cellctl robot urdf NAME`: write a robot file's chain as URDF."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from cellctl.cli.outputs import check_output
from cellctl.outputs import write_text
from cellctl.robots import load_arm


def register(sub: Any) -> None:
    p = sub.add_parser("robot", help="robot description files")
    rsub = p.add_subparsers(dest="robot_command", required=True, metavar="ACTION")
    u = rsub.add_parser("urdf", help="write the URDF of a robot (name under robots/ or a path)")
    u.add_argument("robot", help="robot name, e.g. crs-a255, or a robot .toml path")
    u.add_argument("-o", "--output", type=Path, help="file to write (default: stdout)")
    u.set_defaults(run=_urdf)


def _urdf(args: argparse.Namespace) -> int:
    check_output(args.output, "-o")
    text = load_arm(args.robot).urdf()
    if args.output is None:
        sys.stdout.write(text)
        return 0
    write_text(text, args.output, "-o")
    return 0
