"""A small fake cell for the viewer's tests and bench: the robot's, the plotter's and the
tracker's real streams at their real rates from one thread, and a robot that honours an e-stop
as the real one does (mode stopping, then holding; the joints stop moving).

The arm sweeps its waist to and fro with the pen down, so the ink and the arm's motion are
plain to see; the task point is the measured tip itself, 0.1 mm off, so the tip error is known.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from cellctl.bus import clock
from cellctl.bus.config import BusConfig
from cellctl.bus.keys import key
from cellctl.bus.messages import (
    Command,
    EStop,
    JointState,
    Message,
    RobotMode,
    Status,
    TaskPoint,
)
from cellctl.bus.session import Bus
from cellctl.devices.streams import pose_message
from cellctl.geometry import Array, inverse, rot_z, transform
from cellctl.recording import RecordingWriter
from cellctl.robots import load_arm

CELL = "fakecell"
RATE_HZ = 500.0  # [Hz] the loop: the palette every tick, joints and task every other
HOME = np.array([0.0, -math.radians(60), math.radians(100), -math.radians(40), 0.0])  # [rad]
SWEEP = 0.5  # [rad] waist amplitude
SWEEP_HZ = 0.25  # [Hz]
ERROR_M = 1e-4  # [m] the task point's offset from the tip
OFFSET_P = np.array([ERROR_M, 0.0, 0.0])  # [m] that offset, in P
X_BW = transform(np.eye(3), [0.38, 0.0, 0.05])  # the plotter frame in B
X_BS = transform(np.eye(3), [0.05, -0.30, 0.0])  # the tracker source in B
X_RP = transform(np.eye(3), [-0.03, -0.02, -0.005])  # the palette in the receiver frame


def _X_WP(t: float) -> Array:
    """The palette on a small circle, turning slowly."""
    return transform(rot_z(0.2 * math.sin(0.5 * t)), [0.02 * math.sin(t), 0.02 * math.cos(t), 0])


class _Robot:
    def __init__(self) -> None:
        self.arm = load_arm("crs-a255")
        self.stopped_at: float | None = None  # [s] motion time the e-stop froze the arm at
        self.reason = ""

    def q(self, t: float) -> Array:
        tau = t if self.stopped_at is None else self.stopped_at
        q = HOME.copy()
        q[0] += SWEEP * math.sin(2 * math.pi * SWEEP_HZ * tau)
        return q


def messages(robot: _Robot, t: float, tick: int, start: float) -> Iterator[tuple[str, Message]]:
    """The messages of loop tick `tick` at cell time `t` (motion time t − start)."""
    tau = t - start
    X_WP = _X_WP(tau)
    yield key(CELL, "plotter", "palette"), pose_message(t, X_WP, "W", "P")
    if tick % 2 == 0:
        q = robot.q(tau)
        yield key(CELL, "robot", "joints"), JointState(stamp=t, q=tuple(q.tolist()))
        tip = robot.arm.fk(q)[:3, 3]
        p_P = (inverse(X_BW @ X_WP) @ np.r_[tip, 1.0])[:3] + OFFSET_P
        task = TaskPoint(stamp=t, p_P=tuple(p_P.tolist()), pen_down=robot.stopped_at is None)
        yield key(CELL, "robot", "task"), task
    if tick % 4 == 0:  # 125 Hz, about the Fastrak's 120
        X_SR = inverse(X_BS) @ X_BW @ X_WP @ inverse(X_RP)
        yield key(CELL, "tracker", "pose"), pose_message(t, X_SR, "S", "R")
    if tick % 20 == 0:
        X_BP = X_BW @ X_WP @ transform(np.eye(3), [0.001, 0.0, 0.0])  # a 1 mm wrong estimate
        yield key(CELL, "robot", "palette_estimate"), pose_message(t, X_BP, "B", "P")
    if tick % 50 == 0:
        if robot.stopped_at is None:
            mode = RobotMode(stamp=t, mode="running")
        else:
            mode = RobotMode(stamp=t, mode="holding", reason=robot.reason)
        yield key(CELL, "robot", "mode"), mode
    if tick % int(RATE_HZ) == 0:
        for device in ("robot", "plotter", "tracker"):
            yield key(CELL, device, "status"), Status(stamp=t, alive=True, rate_hz=RATE_HZ)


class FakeCell:
    """The fake cell on its own bus session, listening on tcp/127.0.0.1:port."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.bus = Bus(BusConfig.listener(port))
        self.robot = _Robot()
        self.estops: list[EStop] = []
        self.commands: list[Command] = []
        self._publishers: dict[str, object] = {}
        self._stop = threading.Event()
        self.bus.subscribe(f"cellctl/{CELL}/*/estop", EStop, self._on_estop)
        self.bus.subscribe(f"cellctl/{CELL}/*/command", Command, self.commands.append)
        for device in ("robot", "plotter", "tracker"):
            self.bus.declare_alive(CELL, device)
        self.start = clock.now()
        self._thread = threading.Thread(target=self._run, name="fake-cell", daemon=True)
        self._thread.start()

    def _on_estop(self, message: EStop) -> None:
        # the real robot begins a controlled stop on its next tick; the fake freezes at once
        self.estops.append(message)
        if self.robot.stopped_at is None:
            self.robot.reason = f"e-stop: {message.reason}"
            self.robot.stopped_at = clock.now() - self.start

    def _put(self, topic: str, message: Message) -> None:
        publisher = self._publishers.get(topic)
        if publisher is None:
            publisher = self._publishers[topic] = self.bus.publisher(topic, type(message))
        publisher.put(message)  # type: ignore[attr-defined]

    def _run(self) -> None:
        period = 1.0 / RATE_HZ
        tick = 0
        next_at = time.monotonic()
        while not self._stop.is_set():
            for topic, message in messages(self.robot, clock.now(), tick, self.start):
                self._put(topic, message)
            tick += 1
            next_at += period
            self._stop.wait(max(next_at - time.monotonic(), 0.0))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.bus.close()


def write_recording(path: Path, seconds: float = 4.0) -> Path:
    """A recording of the fake cell, `seconds` long, as `cellctl run` writes one."""
    robot = _Robot()
    start = 100.0
    with RecordingWriter(path) as writer:
        for tick in range(int(seconds * RATE_HZ)):
            t = start + tick / RATE_HZ
            for topic, message in messages(robot, t, tick, start):
                writer.write_message(topic, message)
    return path
