"""The robot device's tracker-freshness judgement: on time against the tick's time; when its
ticks run late, not at once (their samples wait behind them), but still, once late for longer
than the stale limit, on the wall clock."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from cellctl.bus.messages import PoseSample
from cellctl.devices import robot as robot_device
from cellctl.devices.robot import RobotDevice
from cellctl.devices.robot_config import RobotDeviceConfig

ROOT = Path(__file__).resolve().parents[2]
PERIOD = 1 / 120


@pytest.fixture
def device() -> RobotDevice:
    config = RobotDeviceConfig(task=str(ROOT / "cells" / "tasks" / "ellipse.toml"))
    return RobotDevice(config)


def sample(stamp: float) -> PoseSample:
    return PoseSample(
        stamp=stamp, position=(0.4, 0.0, 0.0), quaternion=(0, 0, 0, 1.0), parent="S", child="R"
    )


def at(monkeypatch: pytest.MonkeyPatch, now: float) -> None:
    monkeypatch.setattr(robot_device.clock, "now", lambda: now)


def feed(device: RobotDevice, until: float) -> None:
    for k in range(int(until / PERIOD) + 1):
        device._watchdog.feed(k * PERIOD, k * PERIOD + 0.005)


def test_on_time_ticks_judge_at_their_own_time(
    device: RobotDevice, monkeypatch: pytest.MonkeyPatch
) -> None:
    feed(device, 1.0)  # the last sample arrived at ≈ 1.005 s
    at(monkeypatch, 1.02)
    assert device._tracker_stale(1.02) == ""
    at(monkeypatch, 1.04)
    assert "no sample arrived" in device._tracker_stale(1.04)


def test_late_ticks_wait_then_judge_on_the_wall_clock(
    device: RobotDevice, monkeypatch: pytest.MonkeyPatch
) -> None:
    feed(device, 1.0)
    queued: Any = device._samples
    # The process was held off the CPU: ticks now run 40 ms behind the clock. Samples keep
    # arriving (queued, not yet fed): not stale, however long the ticks stay late.
    for k in range(100):
        t = 1.01 + k * 1e-3
        queued.append((t + 0.04, sample(t + 0.035)))
        at(monkeypatch, t + 0.04)
        assert device._tracker_stale(t) == "", k
    # The tracker goes quiet while the ticks are still late: stale by the wall clock.
    t_quiet = 1.01 + 100e-3
    verdicts = []
    for k in range(60):
        t = t_quiet + k * 1e-3
        at(monkeypatch, t + 0.04)
        verdicts.append(device._tracker_stale(t))
    first = next(i for i, v in enumerate(verdicts) if v)
    assert "judged late" in verdicts[first]
    # ... as soon as the newest arrival is older than the limit (25 ms), not 40 ms late.
    assert first * 1e-3 == pytest.approx(device._watchdog.limit, abs=2e-3)


def test_a_catch_up_is_late_by_the_wall_clock_not_by_its_ticks(
    device: RobotDevice, monkeypatch: pytest.MonkeyPatch
) -> None:
    feed(device, 1.0)  # the last sample arrived at ≈ 1.005 s; then the process stalled
    # 30 ticks caught up in 1.5 ms of wall time, 40 ms behind: the samples of the stall still
    # wait for the GIL, nothing is queued yet. 30 ms of ticks, but 1.5 ms of lateness.
    for k in range(30):
        t = 1.006 + k * 1e-3
        at(monkeypatch, 1.046 + k * 5e-5)
        assert device._tracker_stale(t) == "", k


def test_a_sample_queued_while_the_loop_yields_takes_the_stop_back(
    device: RobotDevice, monkeypatch: pytest.MonkeyPatch
) -> None:
    feed(device, 1.0)
    at(monkeypatch, 1.04)
    queued: Any = device._samples
    # The bus's callback gets the GIL while the loop sleeps its grace: the sample is queued.
    monkeypatch.setattr(robot_device.time, "sleep", lambda _s: queued.append((1.04, sample(1.035))))
    assert device._tracker_stale(1.04) == ""
    # One that arrives now but was stamped long ago (a tracker re-sending old data) does not.
    queued.clear()
    monkeypatch.setattr(robot_device.time, "sleep", lambda _s: queued.append((1.04, sample(1.0))))
    assert "no sample arrived" in device._tracker_stale(1.04)
    # Without one, the verdict stands.
    queued.clear()
    monkeypatch.setattr(robot_device.time, "sleep", lambda _s: None)
    assert "no sample arrived" in device._tracker_stale(1.04)
