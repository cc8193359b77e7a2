"""The report's tip error is computed only where the palette's truth was recorded: a pen-down
sample inside a gap of the plotter's stream is left out and counted, not interpolated across."""

from __future__ import annotations

import numpy as np

from cellctl.bus.messages import JointState, TaskPoint
from cellctl.cell.report import TRUTH_GAP_S, RunRecord, figures, recording_gaps, tip_trace
from cellctl.robots import load_arm

Q = (0.1, -1.2, 1.4, -0.2, 0.0)


def _record(truth_stamps: np.ndarray, pen_stamps: np.ndarray) -> RunRecord:
    """The arm still at Q, the palette still at the tip (so the error is 0 wherever truth is),
    the pen down at `pen_stamps`."""
    arm = load_arm("crs-a255")
    X_WP = np.eye(4)
    X_WP[:3, 3] = arm.fk(np.array(Q))[:3, 3]  # X_BW = I: P's origin at the tip
    record = RunRecord({}, {}, [(float(t), X_WP) for t in truth_stamps], [], {})
    for t in pen_stamps:
        record.joints[float(t)] = JointState(stamp=float(t), q=Q)
        record.task[float(t)] = TaskPoint(stamp=float(t), p_P=(0.0, 0.0, 0.0), pen_down=True)
    return record


def test_samples_in_a_gap_of_the_truth_are_left_out_and_counted(tmp_path) -> None:
    truth = np.concatenate([np.arange(0.0, 1.0, 0.002), np.arange(3.0, 4.0, 0.002)])  # 2 s gap
    pen = np.arange(0.5, 3.5, 0.004)
    trace = tip_trace(load_arm("crs-a255"), _record(truth, pen), np.eye(4))
    in_gap = int(np.sum((pen > truth[499]) & (pen < truth[500])))
    assert in_gap > 400 and trace.without_truth == in_gap
    assert len(trace.t) == len(pen) - in_gap
    assert np.all(trace.error_mm < 1e-9)
    report = figures(_record(truth, pen), trace, tmp_path / "r.mcap")
    assert report["pen_down_samples_without_truth"] == in_gap


def test_gaps_up_to_the_bound_are_interpolated() -> None:
    truth = np.arange(0.0, 2.0, TRUTH_GAP_S * 0.9)
    pen = np.arange(0.1, 1.9, 0.004)
    trace = tip_trace(load_arm("crs-a255"), _record(truth, pen), np.eye(4))
    assert trace.without_truth == 0 and len(trace.t) == len(pen)


def test_the_report_names_each_stream_whose_recording_has_a_hole() -> None:
    record = _record(np.arange(0.0, 2.0, 0.002), np.arange(0.1, 1.9, 0.004))
    steady = list(np.arange(0.0, 10.0, 0.002))
    tracker = np.arange(1.0, 10.0, 1 / 120)
    tracker[500:] += 0.02  # one late sample: 28 ms, under the bound
    record.stamps = {
        "cellctl/c/plotter/palette": [t for t in steady if not 5.0 < t < 8.5],  # 3.5 s lost
        "cellctl/c/robot/joints": list(np.arange(0.0, 10.0, 0.004)),
        "cellctl/c/robot/status": [float(t) for t in range(10)],  # 1 Hz: not judged
        "cellctl/c/tracker/pose": list(tracker),
    }
    gaps = recording_gaps(record)
    assert set(gaps) == {"cellctl/c/plotter/palette"}, gaps
    hole = gaps["cellctl/c/plotter/palette"]
    assert abs(hole["gap_s"] - 3.502) < 0.003 and abs(hole["after_s"] - 5.0) < 0.003
    assert abs(hole["typical_s"] - 0.002) < 1e-9
