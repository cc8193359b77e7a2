"""The robot device's core on a virtual clock: the approach, pause and resume on the moving
palette, a resume refused after a safety stop, and an unreachable target stopping the arm."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from cellctl.cell.config import CellFile, load_cell
from cellctl.devices.robot_core import PAUSED, RobotCore, default_home
from cellctl.geometry import inverse
from cellctl.robots import Arm, load_arm
from cellctl.sensors.tracker import SimulatedTracker, TrackerSpec
from cellctl.tasks import load_task

ROOT = Path(__file__).resolve().parents[2]
DT = 1e-3


@pytest.fixture(scope="module")
def arm() -> Arm:
    return load_arm("crs-a255")


@pytest.fixture(scope="module")
def cell() -> CellFile:
    return load_cell(ROOT / "cells" / "fixtureless.toml")


class Bench:
    """The core fed by an ideal tracker on the cell's moving palette, tick by tick."""

    def __init__(self, arm: Arm, cell: CellFile) -> None:
        self.cell, self.arm = cell, arm
        self.task = task = load_task(cell.task).timed()
        self.core = RobotCore(arm, task, X_BS=cell.X_BS, X_RP=cell.X_RP, q_home=default_home(arm))
        self.tracker = SimulatedTracker(TrackerSpec(distortion=False, jitter=False))
        self.motion = cell.motion
        self.X_SB, self.X_PR = inverse(cell.X_BS), inverse(cell.X_RP)
        self.t, self.next_sample = 0.0, 0.0
        self.errors: list[tuple[float, float, float]] = []  # (t, τ, tip error [mm]) pen down

    def run(self, seconds: float, until: Callable[[RobotCore], bool] | None = None) -> None:
        for _ in range(round(seconds / DT)):
            self.t += DT
            while self.next_sample <= self.t - self.tracker.spec.latency_s:
                X = self.X_SB @ self.cell.X_BW @ self.motion.X_WP(self.next_sample) @ self.X_PR
                sample = self.tracker.measure(self.next_sample, X)
                self.core.tracker_sample(sample.stamp, sample.X_SR)
                self.next_sample += self.tracker.period
            tick = self.core.tick(self.t)
            if tick.drawing:
                X_BP = self.cell.X_BW @ self.motion.X_WP(self.t)
                tip = (inverse(X_BP) @ np.r_[self.arm.fk(tick.arm.q_measured)[:3, 3], 1.0])[:3]
                e = 1e3 * float(np.linalg.norm(tip - tick.reference.p_P))
                self.errors.append((self.t, tick.task_time, e))
            if until is not None and until(self.core):
                return


def test_pause_holds_and_resume_finishes_the_task_where_it_paused(arm: Arm, cell: CellFile) -> None:
    bench = Bench(arm, cell)
    bench.core.start()
    bench.run(20.0, until=lambda c: c.task_time(c.t) > 3.0)
    tau_paused = bench.core.task_time(bench.t)
    bench.core.pause()
    bench.run(1.0)
    assert bench.core.mode == "holding" and bench.core.reason == PAUSED
    assert bench.core.task_time(bench.t) == pytest.approx(tau_paused, abs=2 * DT)
    held = bench.core.loop.plant.encoders()
    bench.run(0.5)
    np.testing.assert_allclose(bench.core.loop.plant.encoders(), held, atol=1e-4)  # holds
    resumed_at = bench.t
    bench.core.resume()
    bench.run(20.0, until=lambda c: c.mode == "done")
    assert bench.core.mode == "done"
    after = np.array([(t, tau, e) for t, tau, e in bench.errors if t > resumed_at])
    assert after[0, 1] == pytest.approx(tau_paused, abs=0.01)  # drawing resumed where it paused
    last_stroke_end = [seg for seg in bench.task.segments if seg.pen_down][-1].t1
    assert after[-1, 1] == pytest.approx(last_stroke_end, abs=0.01)  # ... and drew to the end
    # Back on the path (an ideal tracker: the in-process chain draws to ~0.1 mm).
    assert float(np.sqrt(np.mean(after[:, 2] ** 2))) < 0.3
    assert float(after[:, 2].max()) < 1.0


def test_resume_after_a_safety_stop_is_refused(arm: Arm, cell: CellFile) -> None:
    bench = Bench(arm, cell)
    bench.core.start()
    bench.run(20.0, until=lambda c: c.task_time(c.t) > 1.0)
    bench.core.stop("e-stop: test")
    bench.run(1.0)
    bench.core.resume()
    bench.run(0.5)
    assert bench.core.mode == "holding"
    assert bench.core.reason == "e-stop: test"


def test_a_target_out_of_reach_stops_the_arm(arm: Arm, cell: CellFile) -> None:
    bench = Bench(arm, cell)
    bench.core.start()
    bench.run(20.0, until=lambda c: c.task_time(c.t) > 1.0)
    bench.core.X_RP = bench.core.X_RP.copy()
    bench.core.X_RP[0, 3] += 1.0  # the palette believed a metre further out: past the reach
    bench.run(1.0)
    assert bench.core.mode == "holding"
    assert bench.core.reason.startswith("cannot follow the task")


def test_a_start_out_of_reach_stops_and_holds_instead_of_raising(arm: Arm, cell: CellFile) -> None:
    """A calibration that puts the tracker source a few metres off (say, millimetres read as
    metres): the task's start is out of reach before the first move. Before, the robot device
    died of the UnreachableError at the start."""
    bench = Bench(arm, cell)
    bench.core.X_BS = bench.core.X_BS.copy()
    bench.core.X_BS[:3, 3] += [3.0, -3.0, 0.0]
    held = bench.core.loop.plant.encoders()
    bench.core.start()
    bench.run(2.0)
    assert bench.core.mode == "holding"
    assert bench.core.reason.startswith("cannot follow the task")
    assert "beyond reach" in bench.core.reason
    np.testing.assert_allclose(bench.core.loop.plant.encoders(), held, atol=1e-3)


def test_a_resume_whose_start_is_out_of_reach_keeps_holding(arm: Arm, cell: CellFile) -> None:
    bench = Bench(arm, cell)
    bench.core.start()
    bench.run(20.0, until=lambda c: c.task_time(c.t) > 1.0)
    bench.core.pause()
    bench.run(1.0)
    bench.core.X_RP = bench.core.X_RP.copy()
    bench.core.X_RP[0, 3] += 1.0  # meanwhile the palette is believed a metre further out
    bench.core.resume()
    bench.run(0.5)
    assert bench.core.mode == "holding"
    assert bench.core.reason.startswith("cannot follow the task")
    bench.core.X_RP[0, 3] -= 1.0
    bench.core.resume()  # refused: the hold is no longer a pause's
    bench.run(0.5)
    assert bench.core.mode == "holding"


def test_the_speed_slider_slows_the_task_clock_and_the_pen_stays_on_the_path(
    arm: Arm, cell: CellFile
) -> None:
    bench = Bench(arm, cell)
    bench.core.start()
    bench.run(20.0, until=lambda c: c.task_time(c.t) > 2.0)
    bench.core.set_speed(0.5)
    slowed_at, tau0 = bench.t, bench.core.task_time(bench.t)
    bench.run(2.0)
    # After the 0.3 s ramp the clock runs at half rate: 2 s of cell time, about 1.08 s of task.
    ramp = bench.core.approach.ramp_s
    expected = ramp * (1.0 + 0.5) / 2 + 0.5 * (2.0 - ramp)
    assert bench.core.task_time(bench.t) - tau0 == pytest.approx(expected, abs=0.01)
    bench.core.set_speed(1.0)
    bench.run(20.0, until=lambda c: c.mode == "done")
    assert bench.core.mode == "done"
    after = np.array([e for t, _, e in bench.errors if t > slowed_at])
    assert float(np.sqrt(np.mean(after**2))) < 0.3
    assert float(after.max()) < 1.0


def test_a_new_task_is_taken_when_done_and_drawn_from_its_start(arm: Arm, cell: CellFile) -> None:
    bench = Bench(arm, cell)
    bench.core.start()
    bench.run(20.0, until=lambda c: c.task_time(c.t) > 1.0)
    assert bench.core.load_task(bench.task) == "the robot is running"  # not mid-task
    square = load_task(ROOT / "cells" / "tasks" / "square.toml").timed()
    bench.core.stop("stop asked")  # an operator's stop: the next task may follow it
    bench.run(1.0)
    assert bench.core.mode == "holding"
    assert bench.core.load_task(square) == ""
    assert (bench.core.mode, bench.core.task_time(bench.t)) == ("starting", 0.0)
    drawn_before = len(bench.errors)
    bench.run(60.0, until=lambda c: c.mode == "done")
    assert bench.core.mode == "done" and bench.core.task is square
    after = np.array([e for _, _, e in bench.errors[drawn_before:]])
    assert len(after) > 0.9 * sum(s.t1 - s.t0 for s in square.segments if s.pen_down) / DT
    assert float(np.sqrt(np.mean(after**2))) < 0.3


def test_no_new_task_after_a_safety_stop(arm: Arm, cell: CellFile) -> None:
    bench = Bench(arm, cell)
    bench.core.start()
    bench.run(20.0, until=lambda c: c.task_time(c.t) > 1.0)
    bench.core.stop("tracker stale: test")
    bench.run(1.0)
    assert bench.core.load_task(bench.task) == "the robot is holding (tracker stale: test)"
    assert bench.core.mode == "holding"
