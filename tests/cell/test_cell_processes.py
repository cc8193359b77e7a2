"""The cell daemon with every device its own process on Zenoh (loopback mesh): the report's
error bound, the recording, the stops on a stale tracker, a killed plotter and an e-stop, a
malformed message rejected without stopping the cell, and an out-of-reach task refused before
any process starts."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from tests.ports import free_port_block

from cellctl.bus import clock
from cellctl.bus.keys import key
from cellctl.bus.messages import EStop
from cellctl.cell.config import CellFile, load_cell
from cellctl.cell.daemon import PhaseControl
from cellctl.cell.run import RunOptions, run_cell
from cellctl.devices.streams import ESTOP, POSE, STREAM_KINDS
from cellctl.recording import read_bus_messages, topics

ROOT = Path(__file__).resolve().parents[2]
CELL_FILE = ROOT / "cells" / "fixtureless.toml"
STALE_BUDGET_S = 3 / 120 + 0.008 + 0.01  # 3 periods + the latency budget + the check's slack
REST_BUDGET_S = 0.5  # [s] from the stop's start to rest: a controlled stop at the drawing speed


@pytest.fixture
def cell(tmp_path: Path) -> CellFile:
    # The calibration is made afresh in each test's directory (1–2 s), not in cells/.
    cell = load_cell(CELL_FILE).with_port(free_port_block())
    return cell.with_calibration(tmp_path / "tracker.calibration.json")


def run(cell: CellFile, tmp_path: Path, **kwargs: Any) -> dict[str, Any]:
    options = RunOptions(run_dir=tmp_path, progress=False, compare_uncorrected=False)
    return run_cell(cell, options, **kwargs)


def drawing_for(seconds: float) -> Any:
    """A condition: the pen has been down for `seconds`."""
    return lambda control: control.watch.pen_down_seconds >= seconds


def test_the_cell_draws_the_ellipse_within_the_bound_and_records_every_stream(
    cell: CellFile, tmp_path: Path
) -> None:
    report = run(cell, tmp_path)
    assert report["ended_by"] == "task done", report
    assert report["final_mode"] == "done"
    assert report["pen_down_seconds"] > 7.5  # two laps of about 4 s
    # The targets, with the default simulated Fastrak (distortion on), calibrated by
    # this run: measured 0.16 mm RMS / 0.34 mm max (with X_BS known exactly but no correction
    # of the field, 1.1 mm RMS).
    assert report["calibration"]["made_now"]
    assert report["calibration"]["residual_rms_mm"] <= 0.25
    assert report["calibration"]["motion_seconds"] <= 60.0
    assert report["tip_error_rms_mm"] <= 0.3
    assert report["tip_error_max_mm"] <= 1.0
    assert all(code == 0 for code in report["exit_codes"].values()), report["exit_codes"]
    recording = Path(report["recording"])
    present = set(topics(recording))
    for device, stream in [
        ("robot", "joints"),
        ("robot", "task"),
        ("robot", "mode"),
        ("robot", "palette_estimate"),
        ("plotter", "palette"),
        ("tracker", "pose"),
        ("robot", "status"),
        ("plotter", "status"),
        ("tracker", "status"),
    ]:
        assert key(cell.name, device, stream) in present
    kinds = {topic.rsplit("/", 1)[-1] for topic, _ in read_bus_messages(recording)}
    assert kinds <= set(STREAM_KINDS)


def test_a_stale_tracker_stops_the_robot_within_its_budget(cell: CellFile, tmp_path: Path) -> None:
    frozen: dict[str, float] = {}

    def freeze_tracker(control: PhaseControl) -> None:
        if "at" not in frozen and drawing_for(1.0)(control):
            os.kill(control.processes["tracker"].process.pid, signal.SIGSTOP)
            frozen["at"], frozen["clock"] = control.elapsed, clock.now()
        elif "at" in frozen and control.mode == "holding" and "thawed" not in frozen:
            os.kill(control.processes["tracker"].process.pid, signal.SIGCONT)
            frozen["thawed"] = control.elapsed

    report = run(cell, tmp_path, faults=freeze_tracker)
    assert report["ended_by"].startswith("safety stop: tracker stale"), report["ended_by"]
    (stop,) = report["stops"]
    assert stop["ended_in"] == "holding"
    assert stop["at_rest_after_s"] < REST_BUDGET_S
    # From the freeze (the tracker's last sample left at most a period before it) to the stop.
    assert 2 / 120 < stop["began"] - frozen["clock"] < STALE_BUDGET_S


def test_a_killed_plotter_stops_the_robot(cell: CellFile, tmp_path: Path) -> None:
    def kill_plotter(control: PhaseControl) -> None:
        plotter = control.processes["plotter"].process
        if plotter.poll() is None and drawing_for(1.0)(control):
            plotter.kill()

    report = run(cell, tmp_path, faults=kill_plotter)
    # Without the plotter the truth stops, so the tracker's samples stop too: whichever the
    # robot notices first — the token gone or the stale stream — stops it.
    assert "plotter down" in report["ended_by"] or "tracker stale" in report["ended_by"]
    (stop,) = report["stops"]
    assert stop["at_rest_after_s"] < REST_BUDGET_S
    assert report["exit_codes"]["plotter"] == -signal.SIGKILL


def test_an_estop_message_stops_the_robot_and_a_malformed_one_is_rejected(
    cell: CellFile, tmp_path: Path
) -> None:
    # A second run only when the first stopped for another reason before its e-stop went out:
    # this machine's host can stall a device past the tracker watchdog's 25 ms (a full-suite
    # fresh-check saw 25.2 ms, the stop 10 ms before the e-stop was due), and the robot then
    # stops, rightly, without the e-stop being tested.
    for attempt in range(2):
        sent: dict[str, float] = {}
        report = run(cell, tmp_path / f"run{attempt}", faults=_garbage_then_estop(sent))
        first = report["stops"][0] if report["stops"] else None
        if first is None or ("estop" in sent and sent["estop"] <= first["began"]):
            break
        print(f"run {attempt}: {first['reason']!r} before the e-stop went out; run again")
    assert report["ended_by"] == "safety stop: e-stop: test pressed the e-stop"
    assert report["rejected_messages"] >= 1  # the recorder refused it too, and kept going
    (stop,) = report["stops"]
    assert stop["at_rest_after_s"] < REST_BUDGET_S


def _garbage_then_estop(sent: dict[str, float]) -> Any:
    """A fault injector: a malformed tracker sample 0.5 s into the drawing, an e-stop at 1.5 s;
    `sent` records when each went out (the bus clock)."""

    def inject(control: PhaseControl) -> None:
        if "garbage" not in sent and drawing_for(0.5)(control):
            garbage = control.bus.publisher(key(control.cell, "tracker", POSE), STREAM_KINDS[POSE])
            garbage.put_raw(b'{"stamp": 1.0, "position": [0, 0], "quaternion": "no"}')
            sent["garbage"] = clock.now()
        elif "estop" not in sent and drawing_for(1.5)(control):
            estop = control.bus.publisher(key(control.cell, "test", ESTOP), EStop)
            sent["estop"] = clock.now()
            estop.put(EStop(stamp=1.0, reason="test pressed the e-stop"))

    return inject


def test_an_out_of_reach_task_is_refused_before_any_motion(tmp_path: Path) -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "cellctl",
            "run",
            str(CELL_FILE),
            "--headless",
            "--task",
            str(ROOT / "cells" / "tasks" / "out-of-reach.toml"),
            "--run-dir",
            str(tmp_path),
            "--port",
            str(free_port_block()),
        ],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2, result.stderr
    assert "unreachable" in result.stderr.lower() or "reach" in result.stderr.lower()
    assert "mm" in result.stderr  # names the point
    assert not list(tmp_path.glob("*.mcap"))  # nothing started, nothing recorded


def test_ctrl_c_brings_the_robot_to_rest_and_keeps_the_recording(tmp_path: Path) -> None:
    report_path = tmp_path / "report.json"
    daemon = subprocess.Popen(
        [
            *(sys.executable, "-m", "cellctl", "run", str(CELL_FILE), "--headless"),
            *("--no-compare-uncorrected", "--run-dir", str(tmp_path)),
            *("--report", str(report_path), "--port", str(free_port_block())),
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    assert daemon.stderr is not None
    lines = []
    for line in daemon.stderr:  # until the robot runs
        lines.append(line)
        if "robot running" in line:
            break
    time.sleep(3.0)  # approaching, then drawing
    daemon.send_signal(signal.SIGINT)
    _, rest = daemon.communicate(timeout=60)
    log = "".join(lines) + rest
    assert daemon.returncode == 1, log  # ended, but not by the task's end
    report = json.loads(report_path.read_text())
    assert report["ended_by"] == "interrupted (Ctrl-C)", log
    assert report["final_mode"] == "holding"
    (stop,) = report["stops"]
    assert stop["reason"] == "stop asked"
    assert stop["at_rest_after_s"] < REST_BUDGET_S
    assert all(code == 0 for code in report["exit_codes"].values()), report["exit_codes"]
    assert len(list(read_bus_messages(Path(report["recording"])))) > 1000
