"""Cells that hold rigs: the file's rig tables checked by each rig's own config before any
process starts, and a rig's campaign run by the daemon as its own process, its report section
read from the recording."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from tests.ports import free_port_block

from cellctl.cell.config import load_cell
from cellctl.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
SHORT_CAMPAIGN = """
[cell]
name = "pendulum-short"

[bus]
port = {port}

[pendulum]
swing_ups = ["pendulum_energy"]
stabilisers = ["lqg"]
hold_s = 12.0
tip_mass_changes = [0.0]
"""


def test_a_cell_of_rigs_only_has_no_robot(tmp_path: Path) -> None:
    cell = load_cell(ROOT / "cells" / "pendulum.toml")
    assert cell.devices == ("pendulum",) and cell.arm is None
    with pytest.raises(ConfigError, match=r"pendulum\.toml: the cell has no robot"):
        cell.task  # noqa: B018
    with pytest.raises(ConfigError, match="holds no juggler rig"):
        cell.with_rig_settings("juggler", throws=3)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[pendulum]\nhold = 3.0\n", r"\[pendulum\]: unknown key\(s\) hold"),
        ("[pendulum]\nstabilisers = ['pd']\n", "'pd' unknown"),
        ("[world]\nX_BW = { xyz_mm = [0, 0, 0] }\n[pendulum]\n", "world belong to a robot"),
        ("[cell]\nname = 'empty'\n", "holds no device"),
    ],
)
def test_a_bad_rig_table_is_refused_naming_it(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_cell(path)


def test_the_daemon_runs_a_rig_campaign_and_reports_it_from_the_recording(tmp_path: Path) -> None:
    path = tmp_path / "short.toml"
    path.write_text(SHORT_CAMPAIGN.format(port=free_port_block()))
    report_path = tmp_path / "report.json"
    command = [sys.executable, "-m", "cellctl", "run", str(path), "--headless"]
    command += ["--report", str(report_path), "--run-dir", str(tmp_path), "--no-progress"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    report = json.loads(report_path.read_text())
    assert report["ended_by"] == "task done"
    # A 12 s hold cannot meet the 30 s hold target: the run ends as planned and exits 1, as a
    # study cell whose target fails does (before, 0 whatever the targets).
    assert done.returncode == 1, done.stdout + done.stderr
    assert "cellctl: pendulum: targets not met" in done.stderr
    section = report["pendulum"]
    assert section["targets_met"] is False
    assert section["cases"]["nominal"]["targets"]["hold_30s_mse_no_rail"] is False
    assert section["summary_recorded"] and section["trials_recorded"] == 2
    nominal = section["cases"]["nominal"]
    assert nominal["swung_up"] == {"pendulum_energy": True}
    assert nominal["time_to_catch_s"]["pendulum_energy"] < 10.0
    assert nominal["held"] == {"lqg": True}
    assert (tmp_path / "pendulum-short-run.mcap").exists()
    assert "pendulum: rig pendulum, swung_up True" in done.stdout


def test_throws_and_throw_on_the_command_line_set_the_juggler(tmp_path: Path) -> None:
    path = tmp_path / "juggler.toml"
    text = (ROOT / "cells" / "juggler.toml").read_text()
    path.write_text(text.replace("port = 7477", f"port = {free_port_block()}"))
    report_path = tmp_path / "report.json"
    command = [sys.executable, "-m", "cellctl", "run", str(path), "--headless", "--throws", "2"]
    command += ["--throw", "forward", "--report", str(report_path), "--run-dir", str(tmp_path)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    section = json.loads(report_path.read_text())["juggler"]
    assert (section["throw"], section["throws"], section["trials_recorded"]) == ("forward", 2, 2)
    assert 0.0 <= section["catch_rate"] <= 1.0 and section["summary_recorded"]


def test_throws_on_a_cell_without_a_juggler_is_refused(tmp_path: Path) -> None:
    command = [sys.executable, "-m", "cellctl", "run", str(ROOT / "cells" / "pendulum.toml")]
    done = subprocess.run(
        [*command, "--throws", "3"], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 2
    assert "holds no juggler rig (rigs: pendulum)" in done.stderr


def test_the_lab_runs_the_robot_cell_and_every_rig_side_by_side(tmp_path: Path) -> None:
    from cellctl.cell.run import RunOptions, run_cell

    line = tmp_path / "line.toml"
    line.write_text(
        'units = "mm"\n[[stroke]]\ntype = "line"\nfrom = [-20.0, 0.0]\nto = [20.0, 0.0]\n'
    )
    cell = load_cell(ROOT / "cells" / "lab.toml").with_port(free_port_block(6))
    cell = cell.with_calibration(tmp_path / "tracker.calibration.json").with_task(line)
    cell = cell.with_rig_settings("juggler", throws=3)
    cell = cell.with_rig_settings("pendulum", hold_s=12.0)
    assert cell.devices == ("juggler", "pendulum", "plotter", "tracker", "robot")
    report = run_cell(cell, RunOptions(run_dir=tmp_path, progress=False))
    assert report["ended_by"] == "task done", report
    # the figures are the recording's: with a gap in the plotter's truth they are not the run's
    assert report["pen_down_samples_without_truth"] == 0, report["recording_gaps"]
    assert report["tip_error_rms_mm"] < 0.3 and report["pen_down_seconds"] > 0.7
    assert report["juggler"]["trials_recorded"] == 3 and report["juggler"]["summary_recorded"]
    assert report["pendulum"]["summary_recorded"]
    assert report["pendulum"]["cases"]["nominal"]["held"] == {"lqg": True}
