"""Outputs a command writes at the end of long work, checked before the work starts: a path
that cannot be written (or a figure whose format matplotlib does not know) is refused at once,
not after a run or a calibration is done and lost. The writing itself: `cellctl.outputs`."""

from __future__ import annotations

import os
from pathlib import Path

from cellctl.errors import ConfigError


def check_output(path: Path | None, option: str, *, directory: bool = False) -> None:
    """Refuse `path` (given as `option`) unless it can be written: a file (or with `directory`,
    a folder) there, or in folders that can be made, under a writable existing one."""
    if path is None:
        return
    if path.exists() and path.is_dir() != directory:
        kind = "a file" if directory else "a directory"
        raise ConfigError(f"{option} {path}: is {kind}")
    if path.exists() and not directory:  # overwritten in place: its folder need not be writable
        if not os.access(path, os.W_OK):
            raise ConfigError(f"{option} {path}: the file is not writable")
        return
    existing = path if directory and path.exists() else path.parent
    while not existing.exists():  # the writers make the missing folders
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(f"{option} {path}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {path}: the folder {existing} is not writable")


def check_plot(path: Path | None, option: str = "--plot") -> None:
    """Refuse a figure path that cannot be written (as `check_output`) or whose extension
    matplotlib cannot draw (figure.jpgg failed after the whole run); no extension is a PNG."""
    if path is None:
        return
    check_output(path, option)
    if not path.suffix:
        return
    from matplotlib.backend_bases import FigureCanvasBase  # only when a figure is asked for

    formats = FigureCanvasBase.get_supported_filetypes()
    if path.suffix[1:].lower() not in formats:
        raise ConfigError(
            f"{option} {path}: matplotlib cannot write {path.suffix!r} figures "
            f"(formats: {', '.join(sorted(formats))})"
        )
