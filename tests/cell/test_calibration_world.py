"""A simulated cell's calibration remembers the world it was made in: a run after the source
moved (or the field, the plotter frame, the robot changed) calibrates again instead of drawing
20 mm off with the old one and saying "task done"."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cellctl.calibration import load_calibration, save_calibration
from cellctl.calibration.tracker import Residuals, TrackerCalibration
from cellctl.cell import calibrate
from cellctl.cell.config import CellFile, load_cell

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def cell(tmp_path: Path) -> CellFile:
    base = load_cell(ROOT / "cells" / "fixtureless.toml")
    return base.with_calibration(tmp_path / "cal.json")


def _moved(cell: CellFile, dx: float) -> CellFile:
    X_BS = cell.X_BS.copy()
    X_BS[0, 3] += dx
    return dataclasses.replace(cell, arm=dataclasses.replace(cell.require_arm(), X_BS=X_BS))


def _calibration_for(cell: CellFile) -> None:
    assert cell.calibration is not None
    fake = TrackerCalibration(
        X_BS=np.eye(4),
        X_TR=np.eye(4),
        correction=None,
        residuals=Residuals(0.1, 0.01, 0.2, 0.02),
        stops=10,
        held_out=2,
        simulated_world=calibrate.simulated_world(cell),
    )
    save_calibration(fake, cell.calibration)


def test_the_digest_follows_the_world_it_depends_on(cell: CellFile) -> None:
    digest = calibrate.simulated_world(cell)
    assert calibrate.simulated_world(cell) == digest  # repeatable
    assert calibrate.simulated_world(_moved(cell, 0.02)) != digest  # the source moved 20 mm
    assert calibrate.simulated_world(cell.with_port(9000)) == digest  # the bus is no part


def test_the_digest_is_kept_in_the_file(cell: CellFile) -> None:
    _calibration_for(cell)
    assert cell.calibration is not None
    assert load_calibration(cell.calibration).simulated_world == calibrate.simulated_world(cell)


def test_a_calibration_of_this_world_is_used(
    cell: CellFile, monkeypatch: pytest.MonkeyPatch
) -> None:
    _calibration_for(cell)
    monkeypatch.setattr(calibrate, "calibrate_cell", _refuse)
    assert calibrate.ensure_calibration(cell, progress=False)["made_now"] is False


def test_a_calibration_of_another_world_is_made_again(
    cell: CellFile, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    _calibration_for(cell)
    made: list[CellFile] = []

    def calibrate_cell(cell: CellFile, **_: Any) -> dict[str, Any]:
        made.append(cell)
        return {"made_now": True}

    monkeypatch.setattr(calibrate, "calibrate_cell", calibrate_cell)
    moved = _moved(cell, 0.02)
    with caplog.at_level(logging.WARNING, logger="cellctl.cell"):
        figures = calibrate.ensure_calibration(moved, progress=False)
    assert made == [moved]
    assert figures == {"made_now": True, "remade": "the world changed"}
    assert "made in another simulated world" in caplog.text


def _refuse(*_: Any, **__: Any) -> dict[str, Any]:
    raise AssertionError("calibrated again, though the world is the same")
