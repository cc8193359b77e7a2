"""A recorded run as the viewer replays it: every stream read once into arrays, then any
instant looked up by bisection, so the scrubber can jump anywhere."""

from __future__ import annotations

import bisect
import threading
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cellctl.bus.keys import parse_key
from cellctl.bus.messages import JointState, PoseSample, RigState, RobotMode, Status, TaskPoint
from cellctl.devices.streams import (
    JOINTS,
    MODE,
    PALETTE,
    PALETTE_ESTIMATE,
    POSE,
    RIG_STATE,
    STATUS,
    TASK,
    pose_matrix,
)
from cellctl.errors import CellctlError, ConfigError
from cellctl.geometry import Array
from cellctl.recording import read_bus_messages
from cellctl.robots import Arm
from cellctl.view._ink import GAP_S, InkTrace, pose_at, tips_in_palette
from cellctl.view._picture import DeviceRow, Picture

ERROR_WINDOW_S = 10.0  # [s] of tip error shown before the playhead


class _Poses(NamedTuple):
    t: list[float]
    X: list[Array]

    def at(self, t: float) -> Array | None:
        """The newest pose at or before t (None before the first)."""
        i = bisect.bisect_right(self.t, t)
        return self.X[i - 1] if i else None


class Recording:
    """The streams of one cell in a recording, as arrays on the cell clock."""

    def __init__(self, path: Path, arm: Arm, X_BW: Array | None, cell: str | None = None):
        self.path = path
        poses: dict[str, tuple[list[float], list[Array]]] = defaultdict(lambda: ([], []))
        joints: list[JointState] = []
        tasks: dict[float, TaskPoint] = {}
        self.modes: list[RobotMode] = []
        self.status: dict[str, list[Status]] = defaultdict(list)
        seen: dict[str, list[float]] = defaultdict(list)
        rigs: dict[str, list[RigState]] = defaultdict(list)
        cells: set[str] = set()
        for topic, message in read_bus_messages(path):
            try:
                parts = parse_key(topic)
            except ConfigError:
                continue  # not a cell stream
            if cell is not None and parts.cell != cell:
                continue
            cells.add(parts.cell)
            seen[parts.device].append(message.stamp)
            stream = parts.stream
            if stream == JOINTS and isinstance(message, JointState):
                joints.append(message)
            elif stream == TASK and isinstance(message, TaskPoint):
                tasks[message.stamp] = message
            elif stream == MODE and isinstance(message, RobotMode):
                self.modes.append(message)
            elif stream == RIG_STATE and isinstance(message, RigState):
                rigs[parts.device].append(message)
            elif stream == STATUS and isinstance(message, Status):
                self.status[parts.device].append(message)
            elif stream in (PALETTE, PALETTE_ESTIMATE, POSE) and isinstance(message, PoseSample):
                t, X = poses[stream]
                if not t or message.stamp >= t[-1]:
                    t.append(message.stamp)
                    X.append(pose_matrix(message))
        if not joints and not rigs:
            raise CellctlError(
                f"{path}: no robot joints nor rig states recorded; nothing to replay"
            )
        if len(cells) > 1:
            raise CellctlError(
                f"{path}: streams of several cells ({', '.join(sorted(cells))}); choose one"
            )
        self.cell = cells.pop()
        joints.sort(key=lambda j: j.stamp)
        self.joints_t = np.array([j.stamp for j in joints])
        self.joints_q = (
            np.array([j.q for j in joints])
            if joints
            else np.empty((0, len(arm.description.joints)))
        )
        self.rigs = {d: sorted(states, key=lambda s: s.stamp) for d, states in rigs.items()}
        self.rig_t = {d: [s.stamp for s in states] for d, states in self.rigs.items()}
        self.palette = _Poses(*poses[PALETTE])
        self.estimate = _Poses(*poses[PALETTE_ESTIMATE])
        self.tracker = _Poses(*poses[POSE])
        self.task_t = sorted(tasks)
        self.tasks = [tasks[s] for s in self.task_t]
        self.modes.sort(key=lambda m: m.stamp)
        self.mode_t = [m.stamp for m in self.modes]
        self.seen = {d: np.sort(np.array(s)) for d, s in seen.items()}
        self.start = float(min(s[0] for s in self.seen.values()))
        self.end = float(max(s[-1] for s in self.seen.values()))
        self.X_BW = X_BW
        self.truth = bool(self.palette.t) and X_BW is not None
        self._ink(arm, tasks)

    @property
    def duration(self) -> float:
        return self.end - self.start

    def _ink(self, arm: Arm, tasks: dict[float, TaskPoint]) -> None:
        """Every pen-down sample's tip in P and its error, once, for the whole run."""
        keep, X_BP, reference = [], [], []
        for k, stamp in enumerate(self.joints_t.tolist()):
            task = tasks.get(stamp)
            if task is None or not task.pen_down:
                continue
            if self.truth:
                X_WP = pose_at(stamp, self.palette.t, self.palette.X)
                X = None if X_WP is None or self.X_BW is None else self.X_BW @ X_WP
            else:
                X = self.estimate.at(stamp)
            if X is None:
                continue
            keep.append(k)
            X_BP.append(X)
            reference.append(task.p_P)
        self.ink_t = self.joints_t[keep]
        self.ink_p = tips_in_palette(arm, self.joints_q[keep], np.array(X_BP).reshape(-1, 4, 4))
        self.ink_joined = np.r_[False, np.diff(self.ink_t) <= GAP_S][: len(self.ink_t)]
        self.error_mm = 1e3 * np.linalg.norm(
            self.ink_p - np.array(reference).reshape(-1, 3), axis=1
        )


class Playhead:
    """Where the replay is and whether it runs; set from the GUI's threads, read by the
    viewer's."""

    def __init__(self, duration: float, speed: float = 1.0, playing: bool = True) -> None:
        self.duration = duration
        self._lock = threading.Lock()
        self._t = 0.0  # [s] since the recording's start
        self._speed = speed
        self._playing = playing
        self._wall: float | None = None

    def advance(self, wall: float) -> float:
        """The playhead at wall-clock time `wall` [s]; stops at the end."""
        with self._lock:
            if self._playing and self._wall is not None:
                self._t += (wall - self._wall) * self._speed
                if self._t >= self.duration:
                    self._t, self._playing = self.duration, False
            self._wall = wall
            return self._t

    def seek(self, t: float) -> None:
        with self._lock:
            self._t = min(max(t, 0.0), self.duration)

    def set_speed(self, speed: float) -> None:
        with self._lock:
            self._speed = speed

    def toggle(self) -> bool:
        """Play ↔ pause; whether it now plays (from the start again if it was at the end)."""
        with self._lock:
            self._playing = not self._playing
            if self._playing and self._t >= self.duration:
                self._t = 0.0
            return self._playing

    @property
    def playing(self) -> bool:
        return self._playing

    @property
    def t(self) -> float:
        return self._t


class RecordedCell:
    """A `Source` that plays a `Recording` at the playhead."""

    def __init__(self, recording: Recording, playhead: Playhead) -> None:
        self.recording = recording
        self.playhead = playhead
        self.ink = InkTrace()
        self.shown_t = 0.0  # [s] playhead of the last picture

    def picture(self, now: float) -> Picture:
        rec = self.recording
        self.shown_t = self.playhead.advance(now)
        t = rec.start + self.shown_t
        picture = Picture(t=t)
        i = int(np.searchsorted(rec.joints_t, t, side="right"))
        if i:
            picture.q = rec.joints_q[i - 1]
        X_WP = rec.palette.at(t)
        if X_WP is not None and rec.X_BW is not None:
            picture.X_BP = rec.X_BW @ X_WP
        picture.X_BP_estimate = rec.estimate.at(t)
        picture.X_SR = rec.tracker.at(t)
        k = bisect.bisect_right(rec.task_t, t)
        if k:
            task = rec.tasks[k - 1]
            picture.p_P, picture.pen_down = np.asarray(task.p_P), task.pen_down
        m = bisect.bisect_right(rec.mode_t, t)
        if m:
            picture.mode, picture.reason = rec.modes[m - 1].mode, rec.modes[m - 1].reason
        picture.devices = self._devices(t)
        for device, stamps in rec.rig_t.items():
            r = bisect.bisect_right(stamps, t)
            if r:
                state = rec.rigs[device][r - 1]
                picture.rigs[device] = dict(zip(state.names.split(","), state.values, strict=True))
        n = int(np.searchsorted(rec.ink_t, t, side="right"))
        lo = int(np.searchsorted(rec.ink_t, t - ERROR_WINDOW_S))
        picture.error_t, picture.error_mm = rec.ink_t[lo:n], rec.error_mm[lo:n]
        picture.error_truth = rec.truth
        if n < len(self.ink):
            self.ink.truncate(n)
        elif n > len(self.ink):
            a = len(self.ink)
            self.ink.append(rec.ink_t[a:n], rec.ink_p[a:n], rec.ink_joined[a:n])
        return picture

    def _devices(self, t: float) -> list[DeviceRow]:
        rows = []
        for device, stamps in sorted(self.recording.seen.items()):
            j = int(np.searchsorted(stamps, t, side="right"))
            statuses = [s for s in self.recording.status.get(device, []) if s.stamp <= t]
            last = statuses[-1] if statuses else None
            rows.append(
                DeviceRow(
                    device,
                    last.alive if last is not None else None,
                    last.rate_hz if last is not None else None,
                    t - float(stamps[j - 1]) if j else None,
                )
            )
        return rows
