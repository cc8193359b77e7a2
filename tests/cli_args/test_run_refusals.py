"""`cellctl run`: options that do not apply to the cell are refused, not silently ignored, and
a run stopped before its first phase says so (found by an exploratory review: a rig cell took
--compare-uncorrected without a word; Ctrl-C while the viewer waited for its first page
printed "ended by None; recording None")."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import pytest

import cellctl.cell.run
from cellctl.cell.config import load_cell
from cellctl.cell.run import RunOptions, run_cell
from cellctl.cli import main

CELLS = Path(__file__).resolve().parents[2] / "cells"


def _started(*_args: Any, **_kwargs: Any) -> None:
    raise AssertionError("the run started")


@pytest.mark.parametrize("flag", ["--compare-uncorrected", "--no-compare-uncorrected"])
def test_a_rig_cell_refuses_the_robots_comparison(
    flag: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(cellctl.cell.run, "run_phase", _started)
    assert main(["run", str(CELLS / "pendulum.toml"), flag, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"{flag} is about the robot's drawing" in err
    assert "the cell has no robot (rigs: pendulum)" in err


def test_a_run_stopped_before_its_first_phase_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(cellctl.cell.run, "run_phase", _started)
    stopped = threading.Event()
    stopped.set()  # as a Ctrl-C while the viewer waited for its first page leaves it
    options = RunOptions(run_dir=tmp_path, progress=False)
    report = run_cell(load_cell(CELLS / "pendulum.toml"), options, stopped)
    assert report["ended_by"] == "stopped before the cell started"


def test_viewing_a_study_cell_says_there_is_nothing_live(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Before: "tables: unknown key(s) contact, estimator, …" from the cell-file loader."""
    assert main(["view", str(CELLS / "lps-drawing.toml")]) == 2
    err = capsys.readouterr().err
    assert "a study cell runs in-process on a virtual clock" in err
    assert "nothing live to view" in err
