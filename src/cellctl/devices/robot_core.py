"""The robot device's logic without the bus: tracker samples in, one servo period per `tick`.

Each tick the palette estimate X_BP̂(t) = X_BŜ · X_SR̂(t) · X_RP carries the task's point p_P(τ)
into the base frame, the analytic IK into joint targets, ruckig into a jerk-limited setpoint and
the PD servo into torques on the plant (`ArmLoop`). The task clock τ is held at 0 until the tip
has reached the task's start on the moving palette (the approach), so the task begins where it
is written, not wherever the arm happened to be.

Modes (`cellctl.bus.messages.ROBOT_MODES`):

    starting ──start()──▶ running ──task end──▶ stopping ─▶ done
                          ▲  │  stale tracker, device down, e-stop, unreachable, stop(), pause()
                resume()  │  ▼
        (after a pause)  holding ◀──at rest── stopping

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
PAUSED = "pause asked"  # the reason a paused robot holds with
OPERATOR_STOP = "stop asked"  # the reason a robot an operator (or the daemon) stopped holds with


class TaskPoint(Protocol):
    """Where a task wants the tip at one instant (`cellctl.tasks.TaskPoint`)."""

    @property
    def p_P(self) -> Array: ...  # (3,) [m]

    @property
    def v_P(self) -> Array: ...  # (3,) [m/s]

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
    descent_s: float = 0.5  # [s] onto a pen-down point (a resume mid-stroke), from pen-up height
    ramp_s: float = 0.3  # [s] for the task clock to come up to speed where the path moves


class RobotTick(NamedTuple):
    t: float  # [s] cell clock at the end of the tick
    arm: ArmTick
    reference: TaskPoint  # where the task wanted the tip (P frame)
    task_time: float  # [s] τ
    mode: str
    drawing: bool  # the pen is down on the task: running, the task clock running, a pen-down τ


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
        self._task_start: float | None = None  # [s] cell time the task clock ran; None: approaching
        self._task_from = 0.0  # [s] τ the task clock runs from (0, or where a pause left it)
        self._pause_requested = False
        self._resume_requested = False
        self._paused_at: float | None = None  # [s] τ where the task was paused (resumable)
        task_file = getattr(task, "task", None)  # a cellctl.tasks.TimedPath knows its pen heights
        self._pen_lift = (
            float(task_file.pen_up - task_file.pen_down) if task_file is not None else 0.01
        )
        self._approach_pen_down = False  # approaching a pen-down point: travel lifted
        self._descent_start: float | None = None  # [s] when the descent onto it began
        self._ramp_s = 0.0  # [s] of the task clock's ramp at the current (re)start
        self._rate_from = 0.0  # the task clock's rate the ramp starts from
        self.speed = 1.0  # the task clock's rate: the operator's speed, 1 = the task's timing
        self._approach_since = 0.0
        self._settled = 0
        self._stop_requested: str | None = None
        self._done_when_at_rest = False
        self._start_requested = False
        self.stop_started: float | None = None  # [s] when the current stop began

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
        """A controlled stop, then hold (the first reason given is kept). Not resumable."""
        if self._stop_requested is None:
            self._stop_requested = reason

    def pause(self) -> None:
        """A controlled stop that `resume` can take back: the task clock stops where it was."""
        self._pause_requested = True

    def resume(self) -> None:
        """After a pause: approach the task where it paused on the moving palette, then go on.
        Ignored (logged) after any other stop: those need a new run."""
        self._resume_requested = True

    def load_task(self, task: TaskPath) -> str:
        """Draw `task` next, from its start: taken when the robot is not running (starting,
        done, or holding after a pause or an operator's stop), not after a safety stop, whose
        cause a new task does not remove. Returns why it was refused ("" when taken)."""
        operator = self.reason in (PAUSED, OPERATOR_STOP)
        if not (self.mode in ("starting", "done") or (self.mode == "holding" and operator)):
            return f"the robot is {self.mode}{f' ({self.reason})' if self.reason else ''}"
        self.task = task
        task_file = getattr(task, "task", None)
        if task_file is not None:
            self._pen_lift = float(task_file.pen_up - task_file.pen_down)
        self._task_from, self._task_start, self._paused_at = 0.0, None, None
        self._stop_requested, self._pause_requested, self._resume_requested = None, False, False
        if self.mode != "starting":
            self.mode, self.reason = "starting", ""
            self._start_requested = True  # approach the new task's start from where the arm is
        return ""

    @property
    def ready(self) -> bool:
        s = self.estimator.last_stamp
        return (
            self._first_stamp is not None and s is not None and s - self._first_stamp >= WARM_UP_S
        )

    # -- the estimate and the task in B ----------------------------------------------------
    def X_BP(self, t: float) -> Array:
        X_BP: Array = self.X_BS @ self.estimator.pose(t) @ self.X_RP
        return X_BP

    def task_time(self, t: float) -> float:
        """τ at cell time t: held while approaching, running while drawing. Resumed where the
        task was moving, the clock's rate ramps from 0 to 1 over `ramp_s` (a smoothstep), so
        the tip speeds up onto the stroke instead of being asked to jump to its speed."""
        if self._task_start is None:
            return self._task_from
        elapsed, ramp = max(t - self._task_start, 0.0), self._ramp_s
        r0, r1 = self._rate_from, self.speed
        if ramp > 0.0:
            # the rate goes r0 → r1 on a smoothstep: ∫ = ramp·(r0·x + (r1 − r0)·(x³ − x⁴/2))
            x = min(elapsed / ramp, 1.0)
            run = ramp * (r0 * x + (r1 - r0) * (x**3 - 0.5 * x**4))
            elapsed = run + r1 * max(elapsed - ramp, 0.0)
        else:
            elapsed *= r1
        return min(self._task_from + elapsed, self.task.duration)

    def set_speed(self, rate: float) -> None:
        """Run the task clock at `rate` × the task's own timing from now on (the operator's
        speed slider), ramping onto it over `ramp_s`: the path is the same, only slower."""
        if self._task_start is not None:  # re-anchor the running clock where it is now
            self._task_from = self.task_time(self.t)
            self._rate_from = self._rate_now(self.t)
            self._task_start, self._ramp_s = self.t, self.approach.ramp_s
        self.speed = float(rate)

    def _rate_now(self, t: float) -> float:
        if self._task_start is None:
            return 0.0
        ramp = self._ramp_s
        x = min(max(t - self._task_start, 0.0) / ramp, 1.0) if ramp > 0.0 else 1.0
        return self._rate_from + (self.speed - self._rate_from) * x * x * (3.0 - 2.0 * x)

    def _lift(self, t: float) -> float:
        """[m] above the task point while approaching a pen-down point (a resume mid-stroke):
        the arm travels there at pen-up height, then descends over `descent_s`, so no stray ink
        is laid on the palette that moved meanwhile."""
        if self._task_start is not None or not self._approach_pen_down:
            return 0.0
        if self._descent_start is None:
            return self._pen_lift
        s = min(max((t - self._descent_start) / self.approach.descent_s, 0.0), 1.0)
        return self._pen_lift * (1.0 - s * s * (3.0 - 2.0 * s))

    def _pose_at(self, t: float) -> Array:
        X_BP = self.X_BP(t)
        p_P = self.task.at(self.task_time(t)).p_P + np.array([0.0, 0.0, self._lift(t)])
        return pitch_roll_target(X_BP[:3, :3] @ p_P + X_BP[:3, 3], 0.0, 0.0)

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
        elif self.mode == "running" and self._pause_requested:
            self._paused_at = self.task_time(now)
            self._begin_stop(now, PAUSED)
        elif self.mode == "holding" and self._resume_requested:
            self._resume(now)
        self._pause_requested = self._resume_requested = False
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
        tau = self.task_time(now)
        reference = self.task.at(tau)
        drawing = self.mode == "running" and self._task_start is not None and reference.pen_down
        return RobotTick(now, arm_tick, reference, tau, self.mode, bool(drawing))

    def _resume(self, now: float) -> None:
        if self.reason != PAUSED or self._paused_at is None or self._stop_requested is not None:
            logger.warning("resume ignored: the robot holds after %r, not a pause", self.reason)
            return
        self._paused_at = None
        self._begin_run(now)  # the task clock is held where the pause stopped it

    def _begin_run(self, now: float) -> None:
        q = self.loop.plant.encoders()
        try:  # the task's start, where the palette is believed to be, must be reachable
            targets = JointTargets(self.arm, self._pose_at, dt=self.dt, t0=now, q_ref=q)
        except CellctlError as error:
            reason = f"cannot follow the task: {error}"
            logger.error("the task's start: %s", reason)
            if self.mode == "holding":  # a resume: keep holding, and say why it cannot go on
                self.reason = reason
            else:
                self._begin_stop(now, reason)
            return
        self._targets = targets
        self.mode, self.reason = "running", ""
        self._approach_since, self._settled = now, 0
        self._approach_pen_down = bool(self.task.at(self._task_from).pen_down)
        self._descent_start = None
        logger.info("running: approaching the task at τ = %.2f s", self._task_from)

    def _run_tick(self, now: float) -> ArmTick:
        assert self._targets is not None
        target = self._targets.advance()
        arm_tick = self.loop.tick(*target)
        if self._task_start is None:
            self._check_approach(now, arm_tick)
        elif self.task_time(now) >= self.task.duration:
            self._begin_stop(now, "task done", done=True)
        return arm_tick

    def _check_approach(self, now: float, arm_tick: ArmTick) -> None:
        if self._descent_start is not None:  # descending onto a pen-down point: timed
            if now - self._descent_start >= self.approach.descent_s:
                self._start_clock(now)
            return
        tip = self.arm.fk(arm_tick.plant.q)[:3, 3]
        goal = self._pose_at(now)[:3, 3]
        close = float(np.linalg.norm(tip - goal)) < self.approach.tolerance_m
        self._settled = self._settled + 1 if close else 0
        if self._settled >= self.approach.settle_ticks:
            if self._approach_pen_down:
                self._descent_start = now
            else:
                self._start_clock(now)
        elif now - self._approach_since > self.approach.timeout_s:
            self._begin_stop(now, f"the task's start not reached in {self.approach.timeout_s} s")

    def _start_clock(self, now: float) -> None:
        moving = float(np.linalg.norm(self.task.at(self._task_from).v_P)) > 1e-9
        self._ramp_s = self.approach.ramp_s if moving else 0.0
        self._rate_from = 0.0 if moving else self.speed
        self._task_start = now
        logger.info(
            "at the task (τ = %.2f s) after %.2f s: drawing",
            self._task_from,
            now - self._approach_since,
        )

    def _begin_stop(self, now: float, reason: str, *, done: bool = False) -> None:
        if self.mode in ("stopping", "holding", "done"):
            return
        self.mode, self.reason = "stopping", reason
        self._task_from, self._task_start = self.task_time(now), None  # the task clock stops
        self._ramp_s = 0.0
        self._done_when_at_rest = done
        self.stop_started = now
        (logger.info if done else logger.warning)("stopping: %s", reason)

    def _stop_tick(self, now: float) -> ArmTick:
        arm_tick = self.loop.tick_stop()
        at_rest = (
            arm_tick.setpoint.result.value == "finished"
            and float(np.max(np.abs(arm_tick.plant.v))) < 1e-3
        )
        if self.mode == "stopping" and at_rest:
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
