"""The fixtureless cell in one process, on a virtual clock: palette motion, tracker, estimator,
workpiece-frame task, IK, ruckig, servo and plant, stepped in lock-step.

Frames (design.md): B robot base, S tracker source, R receiver (riding on the palette), P
palette (the task's frame), W the plotter's frame (the palette moves in it), T tool tip.

    X_BP(t) = X_BW · X_WP(t),   the tracker sees X_SR(t) = X_BS⁻¹ · X_BP(t) · X_RP⁻¹

Each servo tick the estimator predicts X_SR̂ for the next tick, and the task point p_P(t) is
carried through X_BŜ · X_SR̂ · X_RP into B and the IK. The figures are the pen tip's error in the
palette's *true* frame, from the plant's joint angles through FK.

This is the cell's physics without its processes: the devices on Zenoh are still to come.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from cellctl.calibration.simulated import (
    X_TR_DEFAULT,
    CalibrationReport,
    calibrate_simulated_cell,
    default_collection,
)
from cellctl.calibration.tracker import TrackerCalibration
from cellctl.control.arm_loop import ArmLoop, ArmLoopConfig
from cellctl.estimation.palette import PaletteEstimator
from cellctl.geometry import Array, inverse, pitch_roll_target, transform
from cellctl.planning.joint_targets import JointTargets
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.planning.paths import Ellipse
from cellctl.robots import Arm
from cellctl.sensors.tracker import SimulatedTracker, TrackerSample, TrackerSpec

WARM_UP_S = 0.5  # [s] the tracker runs before the arm starts, so the filter has settled
X_BW_DEFAULT = transform(np.eye(3), [0.38, 0.0, 0.05])  # [m] the plotter's frame in B
X_BS_DEFAULT = transform(np.eye(3), [0.05, -0.30, 0.0])  # [m] the source beside the robot
X_RP_DEFAULT = transform(np.eye(3), [-0.03, -0.02, -0.005])  # [m] palette origin from receiver


@dataclass(frozen=True)
class FixturelessSetup:
    motion: PaletteMotion = field(default_factory=PaletteMotion)
    tracker: TrackerSpec = field(default_factory=TrackerSpec)
    ellipse: Ellipse = field(default_factory=Ellipse)
    X_BW: Array = field(default_factory=X_BW_DEFAULT.copy)
    X_BS: Array = field(default_factory=X_BS_DEFAULT.copy)  # the truth, calibrated
    X_RP: Array = field(default_factory=X_RP_DEFAULT.copy)
    loop: ArmLoopConfig = field(default_factory=ArmLoopConfig)
    laps: float = 2.0
    calibration: TrackerCalibration | None = None  # None: X_BS known exactly, no field correction


@dataclass(frozen=True)
class FixturelessRun:
    t: Array  # (N,) [s]
    tip_P: Array  # (N, 3) [m] pen tip in the palette's true frame
    path_P: Array  # (N, 3) [m]
    palette_error_mm: Array  # (N,) [mm] |estimated − true palette origin|
    settle_s: float
    wall_seconds: float

    def report(self) -> dict[str, float]:
        keep = self.t >= self.settle_s
        e = np.linalg.norm(self.tip_P - self.path_P, axis=1)[keep] * 1e3
        return {
            "tip_error_rms_mm": float(np.sqrt(np.mean(e**2))),
            "tip_error_max_mm": float(e.max()),
            "palette_estimate_rms_mm": float(np.sqrt(np.mean(self.palette_error_mm[keep] ** 2))),
            "real_time_factor": float(self.t[-1] / self.wall_seconds),
        }


class _TrackerFeed:
    """Samples the true pose at the tracker's rate and hands each to the estimator once it has
    arrived (its stamp plus the latency)."""

    def __init__(self, setup: FixturelessSetup, estimator: PaletteEstimator) -> None:
        self.tracker = SimulatedTracker(setup.tracker)
        self.estimator = estimator
        self.setup = setup
        self.X_SB, self.X_PR = inverse(setup.X_BS), inverse(setup.X_RP)
        self.next_stamp = -WARM_UP_S
        self.pending: list[TrackerSample] = []

    def X_BP_true(self, t: float) -> Array:
        return self.setup.X_BW @ self.setup.motion.X_WP(t)

    def until(self, now: float) -> None:
        while self.next_stamp <= now:
            X_SR = self.X_SB @ self.X_BP_true(self.next_stamp) @ self.X_PR
            self.pending.append(self.tracker.measure(self.next_stamp, X_SR))
            self.next_stamp += self.tracker.period
        cal = self.setup.calibration
        while self.pending and self.pending[0].available <= now:
            sample = self.pending.pop(0)
            X_SR = cal.correct(sample.X_SR) if cal else sample.X_SR
            self.estimator.update(sample.stamp, X_SR)


def calibrate(
    arm: Arm,
    setup: FixturelessSetup,
    *,
    poses: int | None = None,
    seed: int = 0,
    progress: bool = False,
) -> TrackerCalibration:
    """Calibrate the simulated cell's tracker from a stop-and-go motion of the receiver on the tool
    over the palette's working volume (the true X_BS and distortion stay hidden in the tracker)."""
    return calibrate_with_report(arm, setup, poses=poses, seed=seed, progress=progress)[0]


def calibrate_with_report(
    arm: Arm,
    setup: FixturelessSetup,
    *,
    poses: int | None = None,
    seed: int = 0,
    progress: bool = False,
) -> tuple[TrackerCalibration, CalibrationReport]:
    """`calibrate`, and what it is worth against the simulated world's truth."""
    changes: dict[str, object] = {"seed": seed}
    if poses is not None:
        changes["stops"] = poses
    return calibrate_simulated_cell(
        arm,
        setup.tracker,
        setup.X_BS,
        setup.X_BW,
        X_TR_true=X_TR_DEFAULT,
        collection=default_collection(setup.X_BW, **changes),
        progress=progress,
    )


def run_fixtureless(
    arm: Arm, setup: FixturelessSetup | None = None, *, progress: bool = False
) -> FixturelessRun:
    s = setup or FixturelessSetup()
    estimator = PaletteEstimator()
    feed = _TrackerFeed(s, estimator)

    X_BS_used = s.X_BS if s.calibration is None else s.calibration.X_BS

    def X_BP_estimated(t: float) -> Array:
        return X_BS_used @ estimator.pose(t) @ s.X_RP

    def pose_at(t: float) -> Array:
        X_BP = X_BP_estimated(t)
        return pitch_roll_target(X_BP[:3, :3] @ s.ellipse.at(t).p_P + X_BP[:3, 3], 0.0, 0.0)

    dt = 1.0 / (s.loop.setpoint_rate_hz or s.loop.rate_hz)  # [s] one setpoint (IK) period
    feed.until(0.0)
    targets = JointTargets(arm, pose_at, dt=dt)
    loop = ArmLoop(arm, targets.current().q, s.loop)
    n = round(s.laps * s.ellipse.period / dt)
    t, q, palette_error = np.empty(n), np.empty((n, 5)), np.empty(n)
    start = time.perf_counter()
    for k in tqdm(range(n), desc="fixtureless", unit="tick", disable=not progress, mininterval=0.5):
        now = (k + 1) * dt
        feed.until(now)
        tick = loop.tick(*targets.advance())
        t[k], q[k] = now, tick.plant.q
        palette_error[k] = 1e3 * np.linalg.norm(
            X_BP_estimated(now)[:3, 3] - feed.X_BP_true(now)[:3, 3]
        )
    wall = time.perf_counter() - start
    tips_B = np.c_[arm.fk(q)[:, :3, 3], np.ones(n)]
    tip_P = np.array(
        [(inverse(feed.X_BP_true(tk)) @ p)[:3] for tk, p in zip(t, tips_B, strict=True)]
    )
    settle = min(0.25 * s.ellipse.period, 0.5 * float(t[-1]))
    return FixturelessRun(t, tip_P, s.ellipse.sample(t), palette_error, settle, wall)
