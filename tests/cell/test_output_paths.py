"""Outputs written at the end of long work are checked before it starts: a run or a calibration
is never done and then lost to a path that cannot be written."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from cellctl.cli import main
from cellctl.cli.outputs import check_output
from cellctl.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
CELL = ROOT / "cells" / "fixtureless.toml"


def test_a_file_in_folders_yet_to_be_made_is_accepted(tmp_path: Path) -> None:
    check_output(tmp_path / "new" / "deeper" / "r.json", "--report")
    check_output(tmp_path / "runs", "--run-dir", directory=True)
    check_output(None, "--report")


@pytest.mark.parametrize(
    ("relative", "option", "message"),
    [
        (".", "--report", "is a directory"),  # the folder itself, not a file in it
        ("f/r.json", "--report", "is a file, not a folder"),  # under a file
        ("f", "--run-dir", "is a file"),
    ],
)
def test_a_path_that_cannot_be_written_is_refused_by_its_option(
    tmp_path: Path, relative: str, option: str, message: str
) -> None:
    (tmp_path / "f").touch()
    with pytest.raises(ConfigError, match=f"{option} .*{message}"):
        check_output(tmp_path / relative, option, directory=option == "--run-dir")


@pytest.mark.parametrize(
    "argv",
    [
        ["run", str(CELL), "--headless", "--report", "{tmp}"],
        ["run", str(CELL), "--headless", "--plot", "{tmp}/f/x.png"],
        ["calibrate", "tracker", str(CELL), "--json", "{tmp}/f/c.json"],
        ["calibrate", "tracker", str(CELL), "--output", "{tmp}"],
    ],
)
def test_the_commands_refuse_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    """Before, a run's report was lost after the whole run, and a calibration after its 45 s
    of motion; now the refusal comes at once, before a device process starts."""
    (tmp_path / "f").touch()
    start = time.monotonic()
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    assert time.monotonic() - start < 5.0
    assert "cellctl: --" in capsys.readouterr().err
