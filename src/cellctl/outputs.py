"""Writing what a command or a run ends with: a report as JSON, a text file, a figure. Each
makes the folders it needs, and a failure names the option (or the output) and the path
instead of a traceback. A figure illustrates a report and must never cost it: `draw_figure`
returns its failure as text for the caller to print or to put in the report.

The checks made *before* the work (`cellctl.cli.outputs`) refuse paths these would fail on."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cellctl.errors import ConfigError


def write_text(text: str, path: Path, option: str) -> None:
    """Write `text` to `path` (given as `option`), making its folders; a failure (a full disk,
    a device that refuses writes) is a ConfigError naming the option and the path."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"{option} {path}: cannot write it: {error.strerror}") from None


def write_json(data: Any, path: Path, option: str) -> None:
    """`data` as indented JSON, written as `write_text` writes."""
    write_text(json.dumps(data, indent=2) + "\n", path, option)


def draw_figure(draw: Callable[[Path], object], path: Path, option: str = "--plot") -> str | None:
    """Draw a figure with `draw(path)`, making its folders; its failure as text (None: drawn)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        draw(path)
    except (OSError, ValueError) as error:  # ValueError: a format matplotlib does not know
        return f"{option} {path}: cannot write the figure: {error}"
    return None
