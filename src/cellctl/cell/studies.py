"""Which cell files are studies: a cell file whose [cell] names a `study` is run in-process on
a virtual clock (`cellctl run`), not as device processes, so it has nothing live to view. Read
from the TOML alone, so a command can tell before it imports a cell's machinery (the viewer's
start must not wait for it)."""

from __future__ import annotations

from pathlib import Path

from cellctl.errors import ConfigError
from cellctl.tomlfile import read_toml

STUDIES = ("lps-drawing",)  # the studies a cell file may name in [cell].study


def study_of(path: Path) -> str | None:
    """The in-process study a cell file names in [cell].study, or None (a cell of devices)."""
    try:
        _, data = read_toml(path, "cell file")
    except ConfigError:
        return None  # load_cell names the problem
    cell = data.get("cell", {})
    study = cell.get("study") if isinstance(cell, dict) else None
    if study is not None and study not in STUDIES:
        raise ConfigError(f"{path} [cell].study: {study!r}; known: {', '.join(STUDIES)}")
    return study if isinstance(study, str) else None
