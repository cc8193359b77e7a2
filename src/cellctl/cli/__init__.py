"""The `cellctl` command. Each subcommand module adds its parser; `main` dispatches."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from cellctl.errors import CellctlError

# Each names its module, cellctl.cli.<command>, whose register(subparsers) adds its parser.
COMMANDS = (
    "robot",
    "kin",
    "model",
    "bench",
    "demo",
    "experiment",
    "calibrate",
    "run",
    "replay",
    "view",
    "study",
)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of the command `only` alone: the commands' modules
    import what they run (scipy's signal and stats, the benchmarks: about 1 s together), and
    `cellctl run --view` should not wait for the others' before its viewer is up."""
    parser = argparse.ArgumentParser(
        prog="cellctl", description="Control of fixtureless robot cells."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        if only is None or name == only:
            importlib.import_module(f"cellctl.cli.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = argv[0] if argv and argv[0] in COMMANDS else None
    args = build_parser(command).parse_args(argv)
    try:
        code: int = args.run(args)
    except CellctlError as exc:
        print(f"cellctl: {exc}", file=sys.stderr)
        return 2
    return code
