"""`cellctl replay` as a real process on tcp/127.0.0.1: the test listens on a free loopback
port, the replay connects, and a subscriber here receives the recorded messages in order, with
their timing, optionally restamped; SIGINT stops it cleanly."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from tests.ports import free_port_block, listening_bus

from cellctl.bus import Bus, JointState, Message, PoseSample, Status, now
from cellctl.cli.replay import ReplayConfig
from cellctl.errors import ConfigError
from cellctl.recording import RecordingWriter

CELL = "replaytest"
POSE = f"cellctl/{CELL}/tracker/pose"
STATUS = f"cellctl/{CELL}/tracker/status"
JOINTS = f"cellctl/{CELL}/robot/joints"
T0 = 100.0  # [s] the recording's first stamp


@pytest.fixture
def hub() -> Iterator[tuple[Bus, int]]:
    """The test's own session, listening on a free loopback port."""
    with listening_bus() as hub:
        yield hub


def pose(stamp: float, x: float) -> PoseSample:
    return PoseSample(stamp, (x, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), "S", "R")


def record(path: Path, seconds: float, period: float = 0.01) -> list[tuple[str, Message]]:
    """Poses every `period`, a status every 10 periods, one joint state: as written."""
    written: list[tuple[str, Message]] = []
    with RecordingWriter(path) as rec:
        for k in range(round(seconds / period)):
            stamp = T0 + k * period
            written.append((POSE, pose(stamp, k * 1e-3)))
            if k % 10 == 0:
                written.append((STATUS, Status(stamp, True, 1 / period)))
            if k == 3:
                written.append((JOINTS, JointState(stamp, (0.1, 0.2), (1.0, 2.0))))
        for topic, message in written:
            rec.write_message(topic, message)
    return written


class Received:
    """Everything the test's subscribers got: (topic, message, arrival [s]) in arrival order."""

    def __init__(self, bus: Bus) -> None:
        self.items: list[tuple[str, Message, float]] = []
        self._lock = threading.Lock()
        for topic, kind in ((POSE, PoseSample), (STATUS, Status), (JOINTS, JointState)):
            bus.subscribe(topic, kind, lambda m, t=topic: self._add(t, m))

    def _add(self, topic: str, message: Message) -> None:
        with self._lock:
            self.items.append((topic, message, now()))

    def on(self, topic: str) -> list[Message]:
        with self._lock:
            return [m for t, m, _ in self.items if t == topic]


def start_replay(path: Path, port: int, *args: str) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "cellctl", "replay", str(path)]
    command += ["--connect", f"tcp/127.0.0.1:{port}", "--wait", "10", "--no-progress", *args]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(process: subprocess.Popen[str], timeout: float = 30.0) -> str:
    try:
        out, err = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        pytest.fail(f"replay still running after {timeout} s")
    assert process.returncode == 0, err
    return out


def test_the_recording_arrives_in_order_with_its_timing(
    tmp_path: Path, hub: tuple[Bus, int]
) -> None:
    bus, port = hub
    path = tmp_path / "run.mcap"
    written = record(path, seconds=0.6)
    got = Received(bus)
    out = finish(start_replay(path, port, "--speed", "2"))
    assert f"replayed {len(written)} of {len(written)} messages" in out

    for topic in (POSE, STATUS, JOINTS):
        assert got.on(topic) == [m for t, m in written if t == topic], topic  # unchanged, in order
    arrivals = [a for t, _, a in got.items if t == POSE]
    span = arrivals[-1] - arrivals[0]
    assert span == pytest.approx(0.59 / 2, abs=0.05)  # the recorded 0.59 s, at twice the speed


def test_restamped_messages_are_fresh_on_the_cell_clock_and_topics_can_be_chosen(
    tmp_path: Path, hub: tuple[Bus, int]
) -> None:
    bus, port = hub
    path = tmp_path / "run.mcap"
    written = record(path, seconds=0.5)
    got = Received(bus)
    started = now()
    out = finish(start_replay(path, port, "--restamp", "--topics", "*/pose", "*/joints"))
    poses = [m for t, m, _ in got.items if t == POSE]
    assert f"replayed {len(poses) + 1} of {len(poses) + 1}" in out
    assert got.on(STATUS) == [] and len(got.on(JOINTS)) == 1
    recorded = [m for t, m in written if t == POSE]
    assert len(poses) == len(recorded)
    for sent, original in zip(poses, recorded, strict=True):
        assert isinstance(sent, PoseSample) and isinstance(original, PoseSample)
        assert sent.position == original.position
        assert started < sent.stamp < now()
        gap_now, gap_then = sent.stamp - poses[0].stamp, original.stamp - recorded[0].stamp
        assert gap_now == pytest.approx(gap_then, abs=1e-9)
    for topic, message, arrival in got.items:
        assert 0.0 <= arrival - message.stamp < 0.05, topic  # sent when due, not late


def test_sigint_stops_the_replay_cleanly(tmp_path: Path, hub: tuple[Bus, int]) -> None:
    bus, port = hub
    path = tmp_path / "long.mcap"
    written = record(path, seconds=20.0, period=0.05)
    got = Received(bus)
    process = start_replay(path, port)
    deadline = time.monotonic() + 15.0
    while len(got.on(POSE)) < 5:
        assert time.monotonic() < deadline, "no poses arrived"
        assert process.poll() is None, process.communicate()
        time.sleep(0.01)
    process.send_signal(signal.SIGINT)
    out = finish(process, timeout=5.0)
    assert "stopped after" in out and f"of {len(written)} messages" in out
    assert len(got.items) < len(written)


def test_bad_settings_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="speed"):
        ReplayConfig(path=tmp_path / "x.mcap", speed=0.0)
    path = tmp_path / "plain.mcap"
    with RecordingWriter(path) as rec:
        rec.write("cellctl/x/robot/joints", {"stamp": 1.0, "q": [0.0]})
        rec.write_message(POSE, pose(1.0, 0.0))
    from cellctl.cli import main

    listen = f"tcp/127.0.0.1:{free_port_block(1)}"
    argv = ["replay", str(path), "--listen", listen, "--topics", "*/status", "--no-progress"]
    assert main(argv) == 2


def test_a_recording_with_nothing_intact_is_not_a_successful_replay(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A file torn before its first chunk: before, "replayed 0 messages" and exit code 0."""
    whole = tmp_path / "whole.mcap"
    with RecordingWriter(whole) as rec:
        rec.write_message(POSE, pose(1.0, 0.0))
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(whole.read_bytes()[:40])  # the magic and part of the header
    from cellctl.cli import main

    argv = ["replay", str(torn), "--listen", f"tcp/127.0.0.1:{free_port_block(1)}"]
    assert main([*argv, "--wait", "0", "--no-progress"]) == 1
    assert "no bus message to replay" in capsys.readouterr().err


def test_a_replay_without_an_endpoint_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Before: it played to a session nobody could reach (scouting is off) and said
    "replayed 12875 of 12875 messages"."""
    path = tmp_path / "run.mcap"
    record(path, 0.1)
    from cellctl.cli import main

    assert main(["replay", str(path), "--no-progress"]) == 2
    assert "no --listen or --connect endpoint" in capsys.readouterr().err


def test_a_replay_nobody_listens_to_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Before: `--wait` never waited and the warning could never print."""
    path = tmp_path / "run.mcap"
    record(path, 0.05)
    from cellctl.cli import main

    argv = ["replay", str(path), "--listen", f"tcp/127.0.0.1:{free_port_block(1)}"]
    started = time.monotonic()
    assert main([*argv, "--wait", "0.5", "--no-progress"]) == 0
    assert time.monotonic() - started >= 0.5  # it waited for a subscriber
    assert "no subscriber had matched" in capsys.readouterr().out
