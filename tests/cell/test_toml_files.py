"""Cell, task and robot files that are not clean UTF-8 TOML are refused naming the file (and
the line); a byte-order mark, which some editors write, is read past."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from cellctl.cell.config import load_cell
from cellctl.errors import ConfigError
from cellctl.kinematics.description import load_description
from cellctl.tasks import load_task

ROOT = Path(__file__).resolve().parents[2]
FILES: list[tuple[Path, Callable[[Path], Any]]] = [
    (ROOT / "cells" / "fixtureless.toml", load_cell),
    (ROOT / "cells" / "tasks" / "ellipse.toml", load_task),
    (ROOT / "robots" / "crs-a255.toml", load_description),
]
IDS = ["cell", "task", "robot"]


@pytest.mark.parametrize(("original", "load"), FILES, ids=IDS)
def test_latin1_text_is_refused_naming_the_line(
    tmp_path: Path, original: Path, load: Callable[[Path], Any]
) -> None:
    """Before, a UnicodeDecodeError traceback."""
    copy = tmp_path / original.name
    lines = original.read_bytes().split(b"\n")
    lines.insert(2, b"# caf\xe9")
    copy.write_bytes(b"\n".join(lines))
    with pytest.raises(ConfigError, match=rf"{copy.name}:3: the .* is not UTF-8 text"):
        load(copy)


@pytest.mark.parametrize(("original", "load"), FILES, ids=IDS)
def test_a_byte_order_mark_is_read_past(
    tmp_path: Path, original: Path, load: Callable[[Path], Any]
) -> None:
    """Before: "not valid TOML: Invalid statement (at line 1, column 1)", not naming the mark."""
    copy = original.parent / f".bom-{original.name}"  # beside it: its relative paths hold
    try:
        copy.write_bytes(b"\xef\xbb\xbf" + original.read_bytes())
        assert load(copy) is not None
    finally:
        copy.unlink(missing_ok=True)


@pytest.mark.parametrize(("original", "load"), FILES, ids=IDS)
def test_a_missing_file_is_refused_by_name(
    tmp_path: Path, original: Path, load: Callable[[Path], Any]
) -> None:
    with pytest.raises(ConfigError, match="cannot read the"):
        load(tmp_path / original.name)
