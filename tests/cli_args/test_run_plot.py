"""`cellctl run --plot`: a plot that does not apply (a rig cell has no robot to draw) or whose
format matplotlib lacks is refused before the run, and a plot that fails after it never costs
the report (found by an exploratory review: the juggler's campaign ran, then exit 2 with no
report; lps-drawing's study ran, then a ValueError traceback and no report)."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import cellctl.cell.run
import cellctl.study.lps_drawing_plot
import cellctl.study.lps_drawing_run
from cellctl.cell.config import load_cell
from cellctl.cell.daemon import PhaseResult
from cellctl.cell.run import RunOptions, run_cell
from cellctl.cli import main
from cellctl.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
CELLS = ROOT / "cells"


def _started(*_args: Any, **_kwargs: Any) -> None:
    raise AssertionError("the run started")


def _unknown_format(*_args: Any, **_kwargs: Any) -> None:
    raise ValueError("Format 'jpgg' is not supported")


@pytest.fixture
def no_run(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cellctl.cell.run, "run_cell", _started)
    monkeypatch.setattr(cellctl.cell.run, "run_phase", _started)
    monkeypatch.setattr(cellctl.study.lps_drawing_run, "run_lps_drawing", _started)


@pytest.mark.parametrize(
    ("cell", "plot", "message"),
    [
        ("juggler.toml", "x.png", "the cell has no robot (rigs: juggler)"),
        ("pendulum.toml", "x.png", "the cell has no robot (rigs: pendulum)"),
        ("lps-drawing.toml", "figure.jpgg", "matplotlib cannot write '.jpgg' figures"),
        ("fixtureless.toml", "figure.jpgg", "matplotlib cannot write '.jpgg' figures"),
    ],
)
def test_a_plot_that_cannot_be_drawn_is_refused_before_the_run(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    no_run: None,
    *,
    cell: str,
    plot: str,
    message: str,
) -> None:
    argv = ["run", str(CELLS / cell), "--plot", str(tmp_path / plot)]
    argv += ["--report", str(tmp_path / "r.json"), "--run-dir", str(tmp_path / "runs")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"--plot {tmp_path / plot}" in err or "--plot draws" in err, err
    assert message in err, err


LPS_REPORT = {
    "model_based_rms_mm": 3.0,
    "sensor_based_rms_mm": 0.04,
    "force_rms_n": 0.04,
    "jacobian_error_max_after_1s": 0.03,
    "targets": {"all": True},
}


def test_a_study_cells_plot_that_fails_keeps_the_report(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(
        cellctl.study.lps_drawing_run,
        "run_lps_drawing",
        lambda *a, **k: {**LPS_REPORT, "traces": {}},
    )
    monkeypatch.setattr(cellctl.study.lps_drawing_plot, "plot_lps_drawing", _unknown_format)
    report = tmp_path / "r.json"
    argv = ["run", str(CELLS / "lps-drawing.toml"), "--plot", str(tmp_path / "p.png")]
    # The report is kept, and the exit code says the figure asked for is missing, as demo's
    # and study's do (before, 0).
    assert main([*argv, "--report", str(report), "--no-progress"]) == 1
    written = json.loads(report.read_text())
    assert written["model_based_rms_mm"] == 3.0
    assert "cannot write the figure: Format 'jpgg'" in written["plot_error"]


def _phase(cell: Any, name: str, *_args: Any, **_kwargs: Any) -> PhaseResult:
    trace: Any = np.zeros((0, 3))  # the plot, which would read it, is replaced
    return PhaseResult(name, {"tip_error_rms_mm": 0.1}, "task done", trace)


def test_run_cell_keeps_the_report_when_the_plot_fails(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """run_cell caught only OSError around the plot: a ValueError lost the report."""
    monkeypatch.setattr(cellctl.cell.run, "check_before_motion", lambda cell: {})
    monkeypatch.setattr(cellctl.cell.run, "ensure_calibration", lambda cell, **k: {})
    monkeypatch.setattr(cellctl.cell.run, "run_phase", _phase)
    monkeypatch.setattr(cellctl.cell.run, "plot_runs", _unknown_format)
    report = tmp_path / "r.json"
    options = RunOptions(
        report=report,
        run_dir=tmp_path / "runs",
        progress=False,
        plot=tmp_path / "p.png",
        compare_uncorrected=False,
    )
    run_cell(load_cell(CELLS / "fixtureless.toml"), options, threading.Event())
    written = json.loads(report.read_text())
    assert written["ended_by"] == "task done"
    assert "Format 'jpgg'" in written["plot_error"]


def test_run_cell_refuses_a_plot_of_a_rig_cell_before_the_campaign(
    tmp_path: Path, no_run: None
) -> None:
    options = RunOptions(run_dir=tmp_path / "runs", progress=False, plot=tmp_path / "p.png")
    with pytest.raises(ConfigError, match="the cell has no robot"):
        run_cell(load_cell(CELLS / "juggler.toml"), options, threading.Event())


def test_a_run_whose_figure_failed_exits_1_with_its_report() -> None:
    """The figure asked for is missing: exit 1, as demo and study exit, report or not."""
    from cellctl.cli.run import _exit_code

    assert _exit_code({"ended_by": "task done"}) == 0
    assert _exit_code({"ended_by": "task done", "plot_error": "--plot p.png: ..."}) == 1
    assert _exit_code({"ended_by": "stale tracker"}) == 1
