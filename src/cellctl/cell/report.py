"""A run's figures, computed from its recording alone.

Tip error: for every `joints` sample of the robot there is a `task` sample with the same stamp
(the reference point p_P and the pen state). With the pen down, the tip is carried from the
measured joints through FK into B and through the palette's *true* pose at that stamp,
X_BP = X_BW · X_WP(stamp) (the plotter's `palette` stream, interpolated), into P; the error is
its distance to the reference. Neither the estimator nor the calibration enters the figure.

Only where the truth was recorded: a pen-down sample whose two neighbouring `palette` samples
are more than TRUTH_GAP_S apart (the plotter publishes every 2 ms) has no honest truth, and is
left out of the figures and counted (`pen_down_samples_without_truth`). A full-suite run once
recorded an 8 s gap in the plotter's stream; interpolated across it, the error came to 25 mm.
"""

from __future__ import annotations

import bisect
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cellctl.bus.messages import JointState, PoseSample, RigEvent, RobotMode, Status, TaskPoint
from cellctl.devices.streams import JOINTS, MODE, OUTCOME, PALETTE, STATUS, TASK, pose_matrix
from cellctl.geometry import Array, interpolate_pose, points_in_frames
from cellctl.recording import read_bus_messages
from cellctl.robots import Arm

TRUTH_GAP_S = 0.05  # [s] the widest gap in the palette's truth a tip sample is interpolated in


@dataclass(frozen=True)
class TipTrace:
    t: Array  # (N,) [s] stamps with the pen down
    tip_P: Array  # (N, 3) [m] measured tip in the true palette frame
    reference_P: Array  # (N, 3) [m]
    without_truth: int = 0  # pen-down samples left out: no truth recorded near them

    @classmethod
    def empty(cls, without_truth: int = 0) -> TipTrace:
        return cls(np.empty(0), np.empty((0, 3)), np.empty((0, 3)), without_truth)

    @property
    def error_mm(self) -> Array:
        return np.asarray(1e3 * np.linalg.norm(self.tip_P - self.reference_P, axis=1))


@dataclass
class RunRecord:
    joints: dict[float, JointState]
    task: dict[float, TaskPoint]
    palette: list[tuple[float, Array]]  # (stamp, X_WP) in order
    modes: list[RobotMode]
    status: dict[str, list[Status]]
    stamps: dict[str, list[float]] = field(default_factory=dict)  # every topic's, as recorded


def read_run(path: Path, cell: str, robot: str = "robot", plotter: str = "plotter") -> RunRecord:
    record = RunRecord({}, {}, [], [], {})
    prefix = f"cellctl/{cell}/"
    for topic, message in read_bus_messages(path):
        if not topic.startswith(prefix):
            continue
        record.stamps.setdefault(topic, []).append(message.stamp)
        device, _, stream = topic[len(prefix) :].partition("/")
        if device == robot and stream == JOINTS and isinstance(message, JointState):
            record.joints[message.stamp] = message
        elif device == robot and stream == TASK and isinstance(message, TaskPoint):
            record.task[message.stamp] = message
        elif device == robot and stream == MODE and isinstance(message, RobotMode):
            record.modes.append(message)
        elif device == plotter and stream == PALETTE and isinstance(message, PoseSample):
            record.palette.append((message.stamp, pose_matrix(message)))
        elif stream == STATUS and isinstance(message, Status):
            record.status.setdefault(device, []).append(message)
    record.palette.sort(key=lambda s: s[0])
    return record


def tip_trace(arm: Arm, record: RunRecord, X_BW: Array) -> TipTrace:
    stamps = [s for s in sorted(record.joints) if s in record.task and record.task[s].pen_down]
    truth_t = [s for s, _ in record.palette]
    keep, X_BP, without_truth = [], [], 0
    for s in stamps:
        i = bisect.bisect_right(truth_t, s)
        if i == 0 or i == len(truth_t):
            continue  # outside the truth's span: no honest figure there
        (t0, X0), (t1, X1) = record.palette[i - 1], record.palette[i]
        if t1 - t0 > TRUTH_GAP_S:
            without_truth += 1  # inside a gap in the recorded truth
            continue
        keep.append(s)
        X_BP.append(X_BW @ interpolate_pose(s, t0, X0, t1, X1))
    if not keep:
        return TipTrace.empty(without_truth)
    q = np.array([record.joints[s].q for s in keep])
    tip_P = points_in_frames(arm.fk(q)[:, :3, 3], np.array(X_BP))
    reference = np.array([record.task[s].p_P for s in keep])
    return TipTrace(np.array(keep), tip_P, reference, without_truth)


def recording_gaps(
    record: RunRecord, factor: float = 10.0, floor_s: float = TRUTH_GAP_S
) -> dict[str, dict[str, float]]:
    """Streams whose recording has a hole: a gap between stamps longer than `factor` times
    the stream's typical interval and than `floor_s`, with when it began (after the
    recording's first stamp). Streams of fewer than 20 messages (events, 1 Hz status) are not
    judged."""
    starts = [s[0] for s in record.stamps.values() if s]
    gaps: dict[str, dict[str, float]] = {}
    for topic, stamps in record.stamps.items():
        if len(stamps) < 20:
            continue
        t = np.sort(np.asarray(stamps))
        d = np.diff(t)
        typical, k = float(np.median(d)), int(np.argmax(d))
        if d[k] > max(floor_s, factor * typical):
            gaps[topic] = {
                "gap_s": float(d[k]),
                "after_s": float(t[k] - min(starts)),
                "typical_s": typical,
            }
    return gaps


def stops(modes: Iterable[RobotMode]) -> list[dict[str, Any]]:
    """Each stop: why, when it began, and how long the arm took to come to rest."""
    found: list[dict[str, Any]] = []
    previous = None
    for m in modes:
        if previous is not None and m.mode == previous.mode:
            continue
        if m.mode == "stopping":
            found.append({"reason": m.reason, "began": m.stamp, "at_rest_after_s": None})
        elif m.mode in ("holding", "done") and found and found[-1]["at_rest_after_s"] is None:
            found[-1]["at_rest_after_s"] = m.stamp - found[-1]["began"]
            found[-1]["ended_in"] = m.mode
        previous = m
    return found


def figures(record: RunRecord, trace: TipTrace, path: Path) -> dict[str, Any]:
    """The report's figures of one recorded run."""
    e = trace.error_mm
    rates = {d: s[-1].rate_hz for d, s in record.status.items() if s}
    drawn = float(trace.t[-1] - trace.t[0]) if len(trace.t) else 0.0
    return {
        "tip_error_rms_mm": float(np.sqrt(np.mean(e**2))) if len(e) else None,
        "tip_error_max_mm": float(e.max()) if len(e) else None,
        "tip_error_p95_mm": float(np.percentile(e, 95)) if len(e) else None,
        "pen_down_samples": len(e),
        "pen_down_samples_without_truth": trace.without_truth,
        "recording_gaps": recording_gaps(record),
        "pen_down_seconds": drawn,
        "final_mode": record.modes[-1].mode if record.modes else None,
        "stops": stops(record.modes),
        "device_rates_hz": rates,
        "recording": str(path),
    }


def rig_summaries(
    path: Path, cell: str, rigs: Mapping[str, Mapping[str, Any]]
) -> dict[str, dict[str, Any]]:
    """Each rig's report section: its recorded `summary` outcome, with the count of trials
    recorded before it (a rig that ended early has trials but no summary). One pass over the
    recording's outcome streams."""
    topics = {
        f"cellctl/{cell}/{table.get('name', kind)}/{OUTCOME}": kind for kind, table in rigs.items()
    }
    trials = dict.fromkeys(rigs, 0)
    summaries: dict[str, dict[str, Any]] = {}
    if topics:
        for topic, message in read_bus_messages(path, list(topics)):
            if not isinstance(message, RigEvent):
                continue
            kind = topics[topic]
            if message.event == "summary":
                summaries[kind] = json.loads(message.detail)
            else:
                trials[kind] += 1
    return {
        kind: {
            **summaries.get(kind, {}),
            "summary_recorded": kind in summaries,
            "trials_recorded": trials[kind],
        }
        for kind in rigs
    }
