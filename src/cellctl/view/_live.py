"""The live cell as the bus tells it: callbacks that only store, a drain on the viewer's thread.

Every stream of the catalogue (`cellctl.devices.streams`) is subscribed through a wildcard on
the device, as the recorder does. A callback does O(1) work and takes no lock the viewer
holds for long: it keeps the newest message of each stream, appends the joints, task and
palette samples to bounded queues (the ink needs every pen-down sample, not only the newest),
and notes the device's newest stamp. The viewer's thread drains the queues at its own rate.
"""

from __future__ import annotations

import bisect
from collections import deque
from collections.abc import Callable

import numpy as np

from cellctl.bus.messages import (
    JointState,
    Message,
    Notice,
    PoseSample,
    RigEvent,
    RigState,
    RobotMode,
    Status,
    TaskPoint,
)
from cellctl.bus.session import Bus, DeviceEvent, Subscription
from cellctl.devices.streams import (
    COMMAND,
    ESTOP,
    JOINTS,
    MODE,
    NOTICE,
    PALETTE,
    PALETTE_ESTIMATE,
    POSE,
    RIG_STATE,
    STATUS,
    STREAM_KINDS,
    TASK,
    TASK_CHOICE,
    TASK_LOAD,
    pose_matrix,
)
from cellctl.geometry import Array
from cellctl.robots import Arm
from cellctl.view._ink import GAP_S, InkTrace, pose_at, tips_in_palette
from cellctl.view._picture import DeviceRow, Picture

QUEUE = 4096  # samples kept per queue between two drains (16 s of joints at 250 Hz)
PALETTE_KEEP_S = 1.0  # [s] palette history kept to place the ink of late joint samples
WAIT_S = 0.25  # [s] a joint sample waits this long for its task point and palette pose
ERROR_WINDOW_S = 10.0  # [s] of tip error kept for the plot
_SHOWN = tuple(s for s in STREAM_KINDS if s not in (ESTOP, COMMAND, TASK_CHOICE, TASK_LOAD))


class LiveCell:
    """One cell's streams, subscribed on `bus` (which the caller keeps and closes)."""

    def __init__(self, bus: Bus, cell: str, arm: Arm, X_BW: Array | None) -> None:
        self.cell = cell
        self.arm = arm
        self.X_BW = X_BW
        self.ink = InkTrace()
        self.latest: dict[str, Message] = {}  # stream -> newest message
        self.received = 0  # messages the callbacks stored
        self._seen: dict[str, float] = {}  # device -> newest stamp [s]
        self._status: dict[str, Status] = {}
        self._rigs: dict[str, RigState] = {}  # rig device -> its newest state
        self._notices: dict[str, Notice] = {}  # device -> its newest notice
        self._alive: dict[str, bool] = {}
        self._finished: set[str] = set()  # rigs whose summary came: their exit is their end
        self._joints: deque[JointState] = deque(maxlen=QUEUE)
        self._tasks: deque[TaskPoint] = deque(maxlen=QUEUE)
        self._palettes: deque[PoseSample] = deque(maxlen=QUEUE)
        # the viewer thread's own state
        self._pending: list[JointState] = []
        self._task_by_stamp: dict[float, TaskPoint] = {}
        self._palette_t: list[float] = []
        self._palette_X: list[Array] = []
        self._last_ink = (False, -np.inf)  # (pen down, stamp) of the last sample inked
        self._error_t: deque[float] = deque()
        self._error_mm: deque[float] = deque()
        self._subscriptions: list[Subscription[Message]] = [
            bus.subscribe_keyed(f"cellctl/{cell}/*/{s}", STREAM_KINDS[s], self._store(s))
            for s in _SHOWN
        ]
        self._watcher = bus.watch_devices(cell, self._on_device)

    # -- bus callbacks: store only -------------------------------------------------------------

    def _store(self, stream: str) -> Callable[[str, Message], None]:
        queue: deque[Message] | None = {
            JOINTS: self._joints,
            TASK: self._tasks,
            PALETTE: self._palettes,
        }.get(stream)  # type: ignore[assignment]
        latest, seen = self.latest, self._seen

        def on_message(topic: str, message: Message) -> None:
            latest[stream] = message
            seen[topic.split("/", 3)[2]] = message.stamp
            if queue is not None:
                queue.append(message)
            elif stream == STATUS:
                self._status[topic.split("/", 3)[2]] = message  # type: ignore[assignment]
            elif stream == NOTICE:
                self._notices[topic.split("/", 3)[2]] = message  # type: ignore[assignment]
            elif stream == RIG_STATE:
                self._rigs[topic.split("/", 3)[2]] = message  # type: ignore[assignment]
            elif isinstance(message, RigEvent) and message.event == "summary":
                self._finished.add(topic.split("/", 3)[2])
            self.received += 1

        return on_message

    def _on_device(self, event: DeviceEvent) -> None:
        self._alive[event.device] = event.up

    # -- the viewer's thread -------------------------------------------------------------------

    def picture(self, now: float) -> Picture:
        self._drain(now)
        latest = self.latest
        joints = latest.get(JOINTS)
        task = latest.get(TASK)
        mode = latest.get(MODE)
        palette = latest.get(PALETTE)
        estimate = latest.get(PALETTE_ESTIMATE)
        pose = latest.get(POSE)
        picture = Picture(t=now)
        if isinstance(joints, JointState):
            picture.q = np.asarray(joints.q)
        if isinstance(palette, PoseSample) and self.X_BW is not None:
            picture.X_BP = self.X_BW @ pose_matrix(palette)
        if isinstance(estimate, PoseSample):
            picture.X_BP_estimate = pose_matrix(estimate)
        if isinstance(pose, PoseSample):
            picture.X_SR = pose_matrix(pose)
        if isinstance(task, TaskPoint):
            picture.p_P, picture.pen_down = np.asarray(task.p_P), task.pen_down
        if isinstance(mode, RobotMode):
            picture.mode, picture.reason = mode.mode, mode.reason
        picture.devices = self._devices(now)
        picture.error_t = np.fromiter(self._error_t, float, len(self._error_t))
        picture.error_mm = np.fromiter(self._error_mm, float, len(self._error_mm))
        picture.error_truth = self._has_truth
        picture.rigs = {
            device: dict(zip(state.names.split(","), state.values, strict=True))
            for device, state in list(self._rigs.items())
        }
        picture.notices = dict(self._notices)
        return picture

    @property
    def _has_truth(self) -> bool:
        return bool(self._palette_t) and self.X_BW is not None

    def _devices(self, now: float) -> list[DeviceRow]:
        names = sorted(set(self._seen) | set(self._alive))
        rows = []
        for name in names:
            status = self._status.get(name)
            seen = self._seen.get(name)
            rows.append(
                DeviceRow(
                    name,
                    self._alive.get(name),
                    status.rate_hz if status is not None else None,
                    now - seen if seen is not None else None,
                    name in self._finished,
                )
            )
        return rows

    def _drain(self, now: float) -> None:
        """Move the queued samples into the ink and the tip error."""
        while self._tasks:
            task = self._tasks.popleft()
            self._task_by_stamp[task.stamp] = task
        while self._palettes:
            sample = self._palettes.popleft()
            if not self._palette_t or sample.stamp > self._palette_t[-1]:
                self._palette_t.append(sample.stamp)
                self._palette_X.append(pose_matrix(sample))
        while self._joints:
            self._pending.append(self._joints.popleft())
        if self._palette_t and self._palette_t[0] < now - PALETTE_KEEP_S:
            cut = bisect.bisect_left(self._palette_t, now - PALETTE_KEEP_S)
            cut = min(cut, len(self._palette_t) - 2) if len(self._palette_t) > 2 else 0
            del self._palette_t[:cut], self._palette_X[:cut]
        ready, waiting = [], []
        newest_task = max(self._task_by_stamp) if self._task_by_stamp else -np.inf
        newest_palette = self._palette_t[-1] if self._palette_t else -np.inf
        for joints in self._pending:
            late = now - joints.stamp > WAIT_S
            has_task = joints.stamp in self._task_by_stamp
            palette_ok = not self._has_truth or newest_palette >= joints.stamp
            if (has_task and palette_ok) or late:
                ready.append(joints)
            elif joints.stamp > newest_task or not palette_ok:
                waiting.append(joints)
        self._pending = waiting
        self._ink(ready)
        for stamp in [s for s in self._task_by_stamp if s < now - 2 * WAIT_S]:
            del self._task_by_stamp[stamp]
        while self._error_t and self._error_t[0] < now - ERROR_WINDOW_S:
            self._error_t.popleft()
            self._error_mm.popleft()

    def _ink(self, samples: list[JointState]) -> None:
        drawn: list[tuple[JointState, TaskPoint, Array]] = []
        joined: list[bool] = []
        estimate = self.latest.get(PALETTE_ESTIMATE)
        for joints in sorted(samples, key=lambda j: j.stamp):
            task = self._task_by_stamp.get(joints.stamp)
            X_BP: Array | None = None
            if task is not None and task.pen_down:
                if self._has_truth:
                    X_WP = pose_at(joints.stamp, self._palette_t, self._palette_X)
                    X_BP = None if X_WP is None or self.X_BW is None else self.X_BW @ X_WP
                elif isinstance(estimate, PoseSample):
                    X_BP = pose_matrix(estimate)
            was_down, before = self._last_ink
            if task is None or X_BP is None:
                self._last_ink = (False, joints.stamp)
                continue
            drawn.append((joints, task, X_BP))
            joined.append(was_down and joints.stamp - before <= GAP_S)
            self._last_ink = (True, joints.stamp)
        if not drawn:
            return
        t = np.array([j.stamp for j, _, _ in drawn])
        tips = tips_in_palette(
            self.arm, np.array([j.q for j, _, _ in drawn]), np.array([X for _, _, X in drawn])
        )
        reference = np.array([task.p_P for _, task, _ in drawn])
        self.ink.append(t, tips, np.array(joined, dtype=bool))
        self._error_t.extend(t.tolist())
        self._error_mm.extend((1e3 * np.linalg.norm(tips - reference, axis=1)).tolist())

    def close(self) -> None:
        for subscription in self._subscriptions:
            subscription.undeclare()
        self._watcher.undeclare()
