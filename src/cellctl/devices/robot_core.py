"""The robot device's logic without the bus: tracker samples in, one servo period per `tick`.

Each tick the palette estimate X_BP̂(t) = X_BŜ · X_SR̂(t) · X_RP carries the task's point p_P(τ)
into the base frame, the analytic IK into joint targets, ruckig into a jerk-limited setpoint and
the PD servo into torques on the plant (`ArmLoop`). The task clock τ is held at 0 until the tip
has reached the task's start on the moving palette (the approach), so the task begins where it
is written, not wherever the arm happened to be.

Modes (`cellctl.bus.messages.ROBOT_MODES`):

    starting ──start()──▶ running ──task end──▶ stopping ─▶ done
                             │  stale tracker, device down, e-stop, unreachable, stop()
                             ▼
                          stopping ──at rest──▶ holding

A stop is controlled: the setpoint decelerates to rest as fast as the joint limits allow
(`SetpointStream.stop`), then the servo holds that position. The palette may keep moving; the
arm does not follow it any more.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from cellctl.control.arm_loop import ArmLoop, ArmLoopConfig, ArmTick
from cellctl.errors import CellctlError
from cellctl.estimation.palette import PaletteEstimator
from cellctl.geometry import Array, pitch_roll_target
from cellctl.planning.joint_targets import JointTargets
from cellctl.robots import Arm

logger = logging.getLogger("cellctl.devices.robot")

WARM_UP_S = 0.5  # [s] of tracker samples before the arm may start: the filter has settled


class TaskPoint(Protocol):
    """Where a task wants the tip at one instant (`cellctl.tasks.TaskPoint`)."""

    @property
    def p_P(self) -> Array: ...  # (3,) [m]

    @property
    def pen_down(self) -> bool: ...


class TaskPath(Protocol):
    """A timed path in the palette frame (`cellctl.tasks.TimedPath`)."""

    @property
    def duration(self) -> float: ...

    def at(self, t: float) -> TaskPoint: ...


@dataclass(frozen=True)
class ApproachSpec:
    tolerance_m: float = 0.5e-3  # [m] tip within this of the task's start ...
    settle_ticks: int = 50  # ... for this many ticks in a row, then the task clock runs
    timeout_s: float = 10.0  # [s] a start not reached by then stops the robot


class RobotTick(NamedTuple):
    t: float  # [s] cell clock at the end of the tick
    arm: ArmTick
    reference: TaskPoint  # where the task wanted the tip (P frame)
    task_time: float  # [s] τ
    mode: str


class RobotCore:
    """One arm drawing one task on a tracked palette."""

    def __init__(
        self,
        arm: Arm,
        task: TaskPath,
        *,
        X_BS: Array,
        X_RP: Array,
        q_home: Array,
        loop: ArmLoopConfig | None = None,
        correct: Callable[[Array], Array] | None = None,
        estimator: PaletteEstimator | None = None,
        approach: ApproachSpec | None = None,
    ) -> None:
        self.arm, self.task = arm, task
        self.X_BS, self.X_RP = np.asarray(X_BS, float), np.asarray(X_RP, float)
        self.correct = correct
        self.estimator = estimator or PaletteEstimator()
        self.approach = approach or ApproachSpec()
        self.loop = ArmLoop(arm, np.asarray(q_home, float), loop)
        self.dt = self.loop.dt
        self.mode = "starting"
        self.reason = ""
        self.t = 0.0  # [s] cell clock of the last tick
        self._first_stamp: float | None = None
        self._targets: JointTargets | None = None
        self._task_start: float | None = None  # [s] cell time τ = 0 began; None: approaching
        self._approach_since = 0.0
        self._settled = 0
        self._stop_requested: str | None = None
        self._done_when_at_rest = False
        self._start_requested = False
        self.stop_started: float | None = None  # [s] when the current stop began
        self.at_rest: float | None = None  # [s] when it came to rest

    # -- inputs ---------------------------------------------------------------------------
    def tracker_sample(self, stamp: float, X_SR: Array) -> None:
        """A sample taken at `stamp`, as it arrives."""
        if self._first_stamp is None:
            self._first_stamp = stamp
        self.estimator.update(stamp, self.correct(X_SR) if self.correct else X_SR)

    def start(self) -> None:
        """Begin the task once the tracker has warmed up."""
        self._start_requested = True

    def stop(self, reason: str) -> None:
        """A controlled stop, then hold (the first reason given is kept)."""
        if self._stop_requested is None:
            self._stop_requested = reason

    @property
    def ready(self) -> bool:
        s = self.estimator.last_stamp
        return (
            self._first_stamp is not None and s is not None and s - self._first_stamp >= WARM_UP_S
        )

    @property
    def moving(self) -> bool:
        return self.mode in ("running", "stopping")

    # -- the estimate and the task in B ----------------------------------------------------
    def X_BP(self, t: float) -> Array:
        X_BP: Array = self.X_BS @ self.estimator.pose(t) @ self.X_RP
        return X_BP

    def task_time(self, t: float) -> float:
        if self._task_start is None:
            return 0.0
        return min(max(t - self._task_start, 0.0), self.task.duration)

    def _pose_at(self, t: float) -> Array:
        X_BP = self.X_BP(t)
        p_B = X_BP[:3, :3] @ self.task.at(self.task_time(t)).p_P + X_BP[:3, 3]
        return pitch_roll_target(p_B, 0.0, 0.0)

    # -- one servo period -----------------------------------------------------------------
    def tick(self, now: float) -> RobotTick:
        """Advance to `now` = the previous tick's time + dt (the caller keeps the pace)."""
        self.t = now
        if self.mode == "starting" and self._stop_requested is not None:
            self._begin_stop(now, self._stop_requested)
        elif self.mode == "starting" and self._start_requested and self.ready:
            self._begin_run(now)
        elif self.mode == "running" and self._stop_requested is not None:
            self._begin_stop(now, self._stop_requested)
        if self.mode == "running":
            try:
                arm_tick = self._run_tick(now)
            except CellctlError as error:  # an unreachable target, a refused setpoint
                self._begin_stop(now, f"cannot follow the task: {error}")
                arm_tick = self._stop_tick(now)
        elif self.mode in ("starting", "stopping", "holding", "done"):
            arm_tick = self._stop_tick(now)
        else:  # pragma: no cover - a mode the machine above never sets
            raise CellctlError(f"robot in unknown mode {self.mode!r}")
        reference = self.task.at(self.task_time(now))
        return RobotTick(now, arm_tick, reference, self.task_time(now), self.mode)

    def _begin_run(self, now: float) -> None:
        q = self.loop.plant.encoders()
        self._targets = JointTargets(self.arm, self._pose_at, dt=self.dt, t0=now, q_ref=q)
        self.mode, self.reason = "running", ""
        self._approach_since, self._settled = now, 0
        logger.info("running: approaching the task's start")

    def _run_tick(self, now: float) -> ArmTick:
        assert self._targets is not None
        target = self._targets.advance()
        arm_tick = self.loop.tick(*target)
        if self._task_start is None:
            self._check_approach(now, arm_tick)
        elif now - self._task_start >= self.task.duration:
            self._begin_stop(now, "task done", done=True)
        return arm_tick

    def _check_approach(self, now: float, arm_tick: ArmTick) -> None:
        tip = self.arm.fk(arm_tick.plant.q)[:3, 3]
        goal = self._pose_at(now)[:3, 3]
        close = float(np.linalg.norm(tip - goal)) < self.approach.tolerance_m
        self._settled = self._settled + 1 if close else 0
        if self._settled >= self.approach.settle_ticks:
            self._task_start = now
            logger.info("at the task's start after %.2f s: drawing", now - self._approach_since)
        elif now - self._approach_since > self.approach.timeout_s:
            self._begin_stop(now, f"the task's start not reached in {self.approach.timeout_s} s")

    def _begin_stop(self, now: float, reason: str, *, done: bool = False) -> None:
        if self.mode in ("stopping", "holding", "done"):
            return
        self.mode, self.reason = "stopping", reason
        self._done_when_at_rest = done
        self.stop_started, self.at_rest = now, None
        (logger.info if done else logger.warning)("stopping: %s", reason)

    def _stop_tick(self, now: float) -> ArmTick:
        arm_tick = self.loop.tick_stop()
        at_rest = (
            arm_tick.setpoint.result.value == "finished"
            and float(np.max(np.abs(arm_tick.plant.v))) < 1e-3
        )
        if self.mode == "stopping" and at_rest:
            self.at_rest = now
            self.mode = "done" if self._done_when_at_rest else "holding"
            assert self.stop_started is not None
            logger.info(
                "%s: at rest %.0f ms after the stop began (%s)",
                self.mode,
                1e3 * (now - self.stop_started),
                self.reason,
            )
        return arm_tick


def default_home(arm: Arm) -> Array:
    """A ready pose: the arm bent over the space in front of it, well inside every limit."""
    q = np.array([0.0, -math.radians(60), math.radians(100), -math.radians(40), 0.0])
    home: Array = np.clip(q, arm.lower + 0.1, arm.upper - 0.1)
    return home
