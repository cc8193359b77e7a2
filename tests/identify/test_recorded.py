"""Runs from cell recordings: MCAP written by cellctl, read back per joint, diagnosed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cellctl.cli import main
from cellctl.effects import AxisModel, Coulomb, Viscous
from cellctl.errors import ConfigError
from cellctl.identify.recorded import run_from_recording
from cellctl.identify.synthetic import closed_loop_run
from cellctl.recording import RecordingWriter, joints_topic, read_messages, topics


def _record_axis(path: Path, truth: AxisModel, seconds: float = 20.0) -> None:
    """A one-joint rig's closed-loop run written as its joints stream."""
    from cellctl.identify.synthetic import Excitation

    run = closed_loop_run(truth, excitation=Excitation(seconds=seconds))
    with RecordingWriter(path) as rec:
        for t, u, q in zip(run.t, run.u, run.q, strict=True):
            rec.write(
                joints_topic("bench", "rig"),
                {"stamp": float(t), "q": [float(q)], "tau": [float(u)]},
            )


def test_a_recording_round_trips_its_messages(tmp_path: Path) -> None:
    path = tmp_path / "r.mcap"
    with RecordingWriter(path) as rec:
        for k in range(5):
            rec.write(
                "cellctl/x/robot/joints", {"stamp": k * 1e-3, "q": [k, 2.0 * k], "tau": [0.5]}
            )
        rec.write("cellctl/x/tracker/pose", {"stamp": 0.0025, "p": [1.0, 2.0, 3.0]})
    assert topics(path) == ["cellctl/x/robot/joints", "cellctl/x/tracker/pose"]
    stamps = [m.stamp for m in read_messages(path)]
    assert stamps == sorted(stamps) and len(stamps) == 6
    joints = [m.data for m in read_messages(path, {"cellctl/x/robot/joints"})]
    assert [d["q"][1] for d in joints] == [0.0, 2.0, 4.0, 6.0, 8.0]


def test_a_message_without_stamp_is_refused_and_the_file_stays_readable(tmp_path: Path) -> None:
    path = tmp_path / "r.mcap"
    with pytest.raises(ValueError, match="stamp"), RecordingWriter(path) as rec:
        rec.write("cellctl/x/robot/joints", {"stamp": 0.0, "q": [1.0]})
        rec.write("cellctl/x/robot/joints", {"q": [2.0]})
    assert [m.data["q"] for m in read_messages(path)] == [[1.0]]


def test_a_foreign_or_truncated_file_is_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(ConfigError, match=r"bad\.mcap"):
        list(read_messages(bad))
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(ConfigError, match=r"empty\.mcap: not a readable MCAP recording: \w+"):
        list(read_messages(empty))  # before, nothing after the colon


def test_the_demo_recording_gives_each_joint_as_a_run(tmp_path: Path) -> None:
    path = tmp_path / "demo.mcap"
    assert main(["demo", "ellipse", "--laps", "0.3", "--record", str(path)]) == 0
    run = run_from_recording(path, "robot.j2")
    assert len(run) == 1200 and run.dt == pytest.approx(1e-3)
    first = next(read_messages(path)).data
    assert run.q[0] == first["q"][1] and run.u[0] == first["tau"][1]
    with pytest.raises(ConfigError, match=r"robot has 5 joints \(j1 to j5\)"):
        run_from_recording(path, "robot.j6")
    with pytest.raises(ConfigError, match="no joints stream of device 'plotter'"):
        run_from_recording(path, "plotter.j1")
    with pytest.raises(ConfigError, match=r"DEVICE\.jN"):
        run_from_recording(path, "robot")


def test_diagnose_reads_an_axis_from_a_recording(tmp_path: Path) -> None:
    truth = AxisModel(
        "rig", "u", "q", inertia=0.01, gain=1.0, effects=(Viscous(b=0.02), Coulomb(fc=0.05))
    )
    given = truth.without("coulomb")
    rec, model, report = tmp_path / "rig.mcap", tmp_path / "given.toml", tmp_path / "r.json"
    _record_axis(rec, truth)
    given.save(model)
    code = main(
        [
            "model",
            "diagnose",
            str(model),
            "--recording",
            str(rec),
            "--axis",
            "rig.j1",
            "--json",
            str(report),
        ]
    )
    assert code == 0
    out = json.loads(report.read_text())
    assert [n["kind"] for n in out["named"]] == ["coulomb"]
    assert out["named"][0]["params"]["fc"] == pytest.approx(0.05, rel=0.2)
    assert out["gap_after"] <= 0.2 * out["gap_before"]
    assert np.isfinite(out["gap_before"])
