"""`cellctl run` on a study cell ([cell].study): run in-process, its options checked."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cellctl.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_an_unknown_study_is_refused_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "odd.toml"
    path.write_text('[cell]\nstudy = "juggling"\n')
    assert main(["run", str(path)]) == 2
    assert "[cell].study: 'juggling'; known: lps-drawing" in capsys.readouterr().err


def test_options_of_a_process_cell_do_not_apply_to_a_study(
    capsys: pytest.CaptureFixture[str],
) -> None:
    cell = ROOT / "cells" / "lps-drawing.toml"
    assert main(["run", str(cell), "--duration", "3", "--port", "9000"]) == 2
    assert "runs in-process; --duration, --port do not apply" in capsys.readouterr().err


def test_the_lps_drawing_cell_runs_and_reports_its_figures(tmp_path: Path) -> None:
    report_path = tmp_path / "r.json"
    assert (
        main(["run", str(ROOT / "cells" / "lps-drawing.toml"), "--report", str(report_path)]) == 0
    )
    report = json.loads(report_path.read_text())
    assert report["sensor_based_rms_mm"] <= 0.3 < report["model_based_rms_mm"]
    assert report["force_rms_n"] <= 0.2
    assert all(report["targets"].values())
