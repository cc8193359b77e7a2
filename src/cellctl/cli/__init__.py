"""The `cellctl` command. Each subcommand module adds its parser; `main` dispatches."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from cellctl.cli import (
    bench,
    calibrate,
    demo,
    experiment,
    kin,
    model,
    replay,
    robot,
    run,
    study,
    view,
)
from cellctl.errors import CellctlError

COMMANDS = (
    robot,
    kin,
    model,
    bench,
    demo,
    experiment,
    calibrate,
    run,
    replay,
    view,
    study,
)  # each: register(subparsers)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cellctl", description="Control of fixtureless robot cells."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code: int = args.run(args)
    except CellctlError as exc:
        print(f"cellctl: {exc}", file=sys.stderr)
        return 2
    return code
