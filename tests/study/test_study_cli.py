"""`cellctl study friction-compensation` writes its report and its figure."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cellctl.cli import main
from cellctl.effects import Stribeck, Viscous
from cellctl.study import CONTROLLERS, dc_motor_rig


def test_the_study_writes_the_report_and_the_figure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = tmp_path / "fixed.toml"  # what `cellctl model diagnose --out` writes
    dc_motor_rig().truth.with_effects(
        [Viscous(b=0.01), Stribeck(fc=0.8, fs=1.45, vs=1.8, delta=1.1)]
    ).save(model)
    report, figure = tmp_path / "R.json", tmp_path / "F.png"
    argv = ["study", "friction-compensation", "--rig", "dc-motor", "--quick", "--quiet"]
    code = main([*argv, "--model", str(model), "--report", str(report), "--plot", str(figure)])
    assert code == 0
    rep = json.loads(report.read_text())
    for key in ("bench", "ideal_amplifier", "gains_as_printed", "tuned"):
        rows = rep["tables"][key]["rows"]
        assert [r["controller"] for r in rows] == list(CONTROLLERS)
        assert all(0.0 <= r["error_pct"] <= 100.0 + 1e-9 for r in rows)
    assert rep["tables"]["bench"]["rows"][0]["paper_error_pct"] == 0.0490
    assert rep["tables"]["gains_as_printed"]["rows"][0]["error_pct"] == pytest.approx(
        100.0
    )  # never moves
    m = rep["map"]
    assert len(m["error_pct"]) == len(m["amplitudes_nm"]) == 7
    assert len(m["error_pct"][0]) == len(m["frequencies_hz"]) == 9
    assert rep["identification"]["loaded"] is True
    assert rep["tuner"]["beats_hand"] is True
    assert rep["seconds"]["total"] > 0.0
    assert figure.stat().st_size > 50_000
    out = capsys.readouterr().out
    assert "tuner:" in out and "error ordering:" in out


def test_a_missing_model_file_is_an_error_that_names_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "nope.toml"
    code = main(
        [
            "study",
            "friction-compensation",
            "--model",
            str(missing),
            "--report",
            str(tmp_path / "R.json"),
        ]
    )
    assert code == 2
    assert "nope.toml" in capsys.readouterr().err
    assert not (tmp_path / "R.json").exists()


def test_an_unknown_rig_is_refused_with_the_choices(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["study", "friction-compensation", "--rig", "lathe", "--report", "R.json"])
    assert "crs-waist" in capsys.readouterr().err
