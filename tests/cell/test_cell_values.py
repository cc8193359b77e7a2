"""A cell file's values are checked for their type before any process starts: TOML would hand
`plant = "no"` over as a string that Python takes for true, and `rate_hz = "1kHz"` used to
surface as a TypeError traceback, or inside a device process after the others had started."""

from __future__ import annotations

import math
import time
import tomllib
from pathlib import Path
from typing import Any

import pytest
from tests.robot_toml import dump_robot

from cellctl.cell.config import load_cell
from cellctl.cli import main
from cellctl.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
CELL = ROOT / "cells" / "fixtureless.toml"


def _cell_with(tmp_path: Path, table: str, key: str, value: Any) -> Path:
    """The shipped cell with [table].key = value, written beside it (its relative paths hold)."""
    data = tomllib.loads(CELL.read_text(encoding="utf-8"))
    data[table][key] = value
    path = CELL.parent / f".values-{tmp_path.name}.toml"
    path.write_text(dump_robot(data), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("table", "key", "value", "message"),
    [
        ("robot", "rate_hz", "1kHz", r"\[robot\]\.rate_hz: '1kHz' is not a finite number"),
        ("robot", "rate_hz", math.inf, r"\[robot\]\.rate_hz: inf is not a finite number"),
        ("robot", "use_correction", "no", r"use_correction: 'no' is not true or false"),
        ("plotter", "plant", "no", r"\[plotter\]\.plant: 'no' is not true or false"),
        ("plotter", "origin_mm", "ab", r"origin_mm: 'ab' is not a list of 2 numbers"),
        ("plotter", "origin_mm", [1, 2, 3], r"origin_mm: \[1, 2, 3\] is not a list of 2"),
        ("tracker", "spec", "x", r"\[tracker\]\.spec: 'x' is not a table"),
        ("tracker", "spec", {"seed": "zero"}, r"spec\.seed: 'zero' is not an integer"),
        ("tracker", "spec", {"seed": -1}, r"spec: seed -1: must be an integer ≥ 0"),
        ("tracker", "spec", {"sed": 1}, r"\[tracker\]\.spec: unknown key\(s\) sed"),
        ("tracker", "spec", {"distortion": "no"}, r"spec\.distortion: 'no' is not true"),
        ("cell", "compare_uncorrected", "no", r"\[cell\]\.compare_uncorrected: 'no' is not"),
        ("cell", "duration", True, r"\[cell\]\.duration: True is not a positive time"),
        ("bus", "port", True, r"\[bus\]\.port: True is not a port number"),
        # Before: Zenoh's own error, with a Rust source path, naming no key.
        ("bus", "host", 12, r"\[bus\]\.host: 12 is not an IP address or a host name"),
        ("bus", "host", "not a host!", r"\[bus\]\.host: 'not a host!' is not an IP"),
        # Before: "endpoint 't' is not …", the string taken letter by letter.
        ("bus", "connect", "tcp/127.0.0.1:7447", r"\[bus\]\.connect: .* not a list"),
        ("cell", "task", 5, r"\[cell\]\.task: 5 is not a file name"),  # was read as "5"
    ],
)
def test_a_value_of_the_wrong_type_is_refused_naming_file_and_key(
    tmp_path: Path, table: str, key: str, value: Any, message: str
) -> None:
    path = _cell_with(tmp_path, table, key, value)
    try:
        with pytest.raises(ConfigError, match=message) as info:
            load_cell(path)
        assert path.name in str(info.value)
    finally:
        path.unlink()


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        ("--duration", "0", "a duration is a positive number of seconds"),
        ("--duration", "nan", "a duration is a positive number of seconds"),
        ("--port", "0", "a base port is 1 to 65000"),
        ("--port", "65534", "a base port is 1 to 65000"),
    ],
)
def test_cellctl_run_refuses_a_nonsense_duration_or_port(
    capsys: pytest.CaptureFixture[str], flag: str, value: str, message: str
) -> None:
    """Before: --duration nan ran without a limit, --duration 0 started the devices, --port 0
    waited 30 s for devices that could not come up, --port 65534 failed in the third device."""
    with pytest.raises(SystemExit) as info:
        main(["run", str(CELL), "--headless", flag, value])
    assert info.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("table", "key", "value", "message"),
    [
        # Before: a ConfigError traceback from inside the robot process.
        ("robot", "name", "ro/bot", r"\[robot\]\.name='ro/bot' is not allowed"),
        # Before: "device robot did not come up in 30 s".
        ("robot", "name", "tracker", r"\[robot\]\.name: 'tracker' is \[tracker\]'s name too"),
        ("robot", "tracker", "trackr", r"\[robot\]\.tracker: no device 'trackr' in the cell"),
        ("tracker", "plotter", "xy", r"\[tracker\]\.plotter: no device 'xy' in the cell"),
        ("robot", "depends_on", ["plotter", "cam"], r"\[robot\]\.depends_on: no device 'cam'"),
    ],
)
def test_device_names_are_valid_unique_and_refer_to_devices_of_the_cell(
    tmp_path: Path, table: str, key: str, value: Any, message: str
) -> None:
    path = _cell_with(tmp_path, table, key, value)
    try:
        with pytest.raises(ConfigError, match=message):
            load_cell(path)
    finally:
        path.unlink()


def test_a_palette_turning_faster_than_the_joints_can_follow_is_refused_before_motion(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """turn_rate = 500 (rad/s, a slip for 0.5): before, the pre-motion check passed it and the
    robot stopped mid-run on "unreachable"; now `cellctl run` refuses it before any process
    starts, naming the joint and the speed it would need."""
    motion = tomllib.loads(CELL.read_text(encoding="utf-8"))["plotter"]["motion"]
    path = _cell_with(tmp_path, "plotter", "motion", {**motion, "turn_rate": 500.0})
    try:
        start = time.monotonic()
        assert main(["run", str(path), "--headless", "--no-progress"]) == 2
        assert time.monotonic() - start < 10.0
        err = capsys.readouterr().err
        assert "joint would need" in err and "rated" in err
    finally:
        path.unlink()
