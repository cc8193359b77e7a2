"""The LPS drawing study: the seed ellipse on a moving palette, drawn by a miscalibrated arm
twice — with the fixtureless cell's model-based mapping, and with sensor-based control on an
estimated Jacobian — in one process on a virtual clock, deterministic for its seeds.

    result = run_setup(LpsDrawingSetup())          # or, from the cell file's tables:
    report = lps_drawing_run.run_lps_drawing(load_cell_tables(Path("cells/lps-drawing.toml")))
    report["model_based_rms_mm"], report["sensor_based_rms_mm"], report["force_rms_n"]

(a) model-based: the palette pose is known exactly (the true X_BP(t), better than any tracker),
    the task point is carried into B and through the model's analytic IK into ruckig and the PD
    servo, as `cellctl.fixtureless` does. The arm's true geometry differs from its model
    (`lps_drawing_truth`), so the pen lands millimetres off, and the pressing depth the model
    commands (f*/k̂ into the paper) is off by as much: the pen presses too hard or lifts off.
(b) sensor-based: the same start pose; a 1 s exploration (small sinusoids on every joint) gives
    the Jacobian estimator its first estimate; then the hybrid force/position servo
    (`cellctl.control.sensor_hybrid`) steers the tip from the LPS and the force sensor at the
    LPS rate over the PD servo, on the estimated Jacobian. It never sees the truth arm, X_BS, or
    the model's kinematics beyond the start pose and the joint limits.

Figures, over the pen-down part of the task after `settle_s` from the first touch-down:
`*_rms_mm` is the pen tip's in-plane distance from the path in the true palette frame over the
pen-down samples where the pen touches the paper (the ink; a pen held off the paper counts
for nothing), `*_contact_fraction` the share of the pen-down samples (after `settle_s`, the
samples the force figures count) in which the true contact force is > 0 (a target: at least
`MIN_CONTACT_SHARE`), `model_based_rms_3d_mm` the model run's distance from the
point it commands (the path pressed f*/k̂ into the paper; height included, where most of the
miscalibration shows),
`force_rms_n` the true contact force's RMS deviation from the setpoint, and the Jacobian's
relative Frobenius error against the truth arm's R_SB·J_true(q) at every LPS sample, for the
estimate in use (`jacobian_error_*`) and for the model prior alone, R̂_SB·J_model(q) with the
rotation learnt in the exploration (`jacobian_prior_error_*`): what the motion data add is the
difference between the two, and on the committed cell it is nothing. The `*_after_1s` figures
are over the LPS samples stamped from 1 s on; the prior's, over those of them that have the
prior, which is fitted at the exploration's fade-out (duration_s − ramp_s). A task that ends
too soon after 1 s or after the exploration to leave such samples is refused before it runs.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from cellctl.control.sensor_hybrid import HybridInput, HybridServo, HybridServoSpec
from cellctl.errors import ConfigError
from cellctl.estimation.jacobian_base import JacobianEstimator, frobenius_error
from cellctl.estimation.jacobian_model import ModelCorrectedJacobian
from cellctl.estimation.jacobian_prior import fit_rotation
from cellctl.estimation.jacobian_recursive import BroydenJacobian, RlsJacobian
from cellctl.estimation.jacobian_window import WindowedJacobian
from cellctl.estimation.palette import PaletteEstimator
from cellctl.geometry import Array, inverse, pitch_roll_target
from cellctl.planning.joint_targets import JointTargets
from cellctl.robots import ROBOTS_DIR, Arm, load_arm
from cellctl.study.lps_drawing_guard import Guard, GuardInput, GuardSpec, Retreat, Trip
from cellctl.study.lps_drawing_world import World, WorldSpec
from cellctl.tasks import TimedPath, load_task

ESTIMATORS = ("model+correction", "windowed+model", "windowed", "rls", "broyden", "analytic")
_log = logging.getLogger("cellctl")
Progress = Callable[[str, float], None]  # (phase, fraction done in [0, 1])
Series = NDArray[Any]  # a trace's column: times, points, flags


@dataclass(frozen=True)
class Exploration:
    """The sensor run's opening motion: a sinusoid per joint about the start pose."""

    duration_s: float = 1.0  # [s]
    amplitude: tuple[float, ...] = (0.002, 0.002, 0.002, 0.006, 0.015)  # [rad]
    frequency_hz: tuple[float, ...] = (5.3, 7.1, 8.9, 6.1, 9.7)  # [Hz] distinct, so DQ has rank 5
    ramp_s: float = 0.1  # [s] fade in and out


@dataclass(frozen=True)
class EstimatorSpec:
    kind: str = "model+correction"  # one of ESTIMATORS; "analytic": the model's, R_SB registered
    ridge: float = 1e-3  # [rad] windowed: an RMS increment below this counts as unexcited
    stride: int = 4  # [samples] between the ends of an increment
    window: int = 20  # [increments] windowed least squares: 0.1 s at 200 Hz, short because the
    # Jacobian changes by about 30 %/s as the arm crosses the palette
    forgetting: float = 0.98  # [-] RLS, Broyden's trust report
    gain: float = 0.5  # [-] Broyden
    correction_window: int = 200  # [increments] model+correction: 1 s at 200 Hz

    def __post_init__(self) -> None:
        if self.kind not in ESTIMATORS:
            raise ConfigError(f"estimator kind {self.kind!r}; valid: {', '.join(ESTIMATORS)}")

    def build(self, J0: Array) -> JacobianEstimator:
        if self.kind == "model+correction":
            return ModelCorrectedJacobian(
                J0,
                window=self.window,
                correction_window=self.correction_window,
                stride=self.stride,
                ridge=self.ridge,
            )
        if self.kind.startswith("windowed"):
            return WindowedJacobian(J0, window=self.window, stride=self.stride, ridge=self.ridge)
        if self.kind == "broyden":
            return BroydenJacobian(J0, gain=self.gain, stride=self.stride)
        return RlsJacobian(J0, forgetting=self.forgetting, stride=self.stride)


@dataclass(frozen=True)
class LpsDrawingSetup:
    world: WorldSpec = field(default_factory=WorldSpec)
    servo: HybridServoSpec = field(default_factory=HybridServoSpec)
    estimator: EstimatorSpec = field(default_factory=EstimatorSpec)
    exploration: Exploration = field(default_factory=Exploration)
    guard: GuardSpec = field(default_factory=GuardSpec)
    robot: str = "crs-a255"
    task: str = str(ROBOTS_DIR.parent / "cells" / "tasks" / "ellipse.toml")  # the seed ellipse
    start_s: float = 1.5  # [s] the task clock starts here (both runs: the same palette phase)
    settle_s: float = 0.0  # [s] after the first touch-down, excluded from the figures (0: none)
    duration_s: float | None = None  # [s] of task time; None: the whole task


def press_depth_z(z_task: float, depth: float, ramp: float = 0.002) -> float:
    """The tip's z target [m] for a task height z_task: pressed `depth` below the paper at the
    paper, blended to no offset at `ramp` [m] above it, so approach and retract stay smooth."""
    return z_task - depth * max(0.0, 1.0 - z_task / ramp)


@dataclass
class _Trace:
    t: list[float] = field(default_factory=list)
    tip_P: list[Array] = field(default_factory=list)
    path_P: list[Array] = field(default_factory=list)
    pen_down: list[bool] = field(default_factory=list)
    force: list[float] = field(default_factory=list)

    def add(self, t: float, tip: Array, path: Array, down: bool, force: float) -> None:
        self.t.append(t)
        self.tip_P.append(tip)
        self.path_P.append(path)
        self.pen_down.append(down)
        self.force.append(force)

    def arrays(self) -> dict[str, Series]:
        return {
            "t": np.array(self.t),
            "tip_P": np.array(self.tip_P),
            "path_P": np.array(self.path_P),
            "pen_down": np.array(self.pen_down),
            "force": np.array(self.force),
        }


class _Task:
    """The task on the cell clock: task time τ = t − start, path points in P with the press."""

    def __init__(self, path: TimedPath, start: float, depth: float, end: float) -> None:
        self.path, self.start, self.depth, self.end = path, start, depth, end

    def at(self, t: float) -> tuple[Array, bool]:
        point = self.path.at(t - self.start)
        p = point.p_P.copy()
        p[2] = press_depth_z(float(p[2]), self.depth)
        return p, point.pen_down and self.start <= t


MIN_CONTACT_SHARE = 0.95  # [-] of the pen-down time the pen must touch the paper (ink)


def _figures(trace: dict[str, Series], setpoint: float, settle: float) -> dict[str, float]:
    """The ink and force figures over the pen-down time after `settle`.

    The ink is where the pen touches the paper: the in-plane error counts only the pen-down
    samples in contact (true force > 0; a pen held above the paper draws nothing, however close
    to the path). `contact_fraction` is the share of the pen-down samples after `settle` that
    are in contact, the same samples the force figures count: every one, as a lifted pen is
    `setpoint` off. With no contact at all the ink figures are NaN (no ink to measure), and the
    targets fail.
    """
    down = trace["pen_down"]
    if not down.any():
        raise ConfigError("the task never put the pen down: nothing to measure")
    t0 = float(trace["t"][down][0])
    keep = down & (trace["t"] >= t0 + settle)
    if not keep.any():
        raise ConfigError(
            f"no pen-down time after the {settle} s settle: lengthen duration_s or shorten settle_s"
        )
    inked = keep & (trace["force"] > 0.0)
    offset = trace["tip_P"] - trace["path_P"]
    e = np.linalg.norm(offset[inked, :2], axis=1) * 1e3
    e3 = np.linalg.norm(offset[inked], axis=1) * 1e3
    f = trace["force"][keep]
    return {
        "rms_mm": float(np.sqrt(np.mean(e**2))) if e.size else math.nan,
        "rms_3d_mm": float(np.sqrt(np.mean(e3**2))) if e.size else math.nan,
        "max_mm": float(e.max()) if e.size else math.nan,
        "force_rms_n": float(np.sqrt(np.mean((f - setpoint) ** 2))),
        "force_max_n": float(np.abs(f - setpoint).max()),
        "contact_fraction": float(np.mean(f > 0.0)),  # of `keep`: inked / kept
    }


def _turned_model(arm: Arm, R_SB: Array) -> Callable[[Array], Array]:
    """The model's tip Jacobian turned into S: q (5,) [rad] -> R̂_SB·J_model(q) (3, 5)."""

    def model(q: Array) -> Array:
        J: Array = R_SB @ arm.jacobian(q)[:3]
        return J

    return model


def _start_pose(arm: Arm, world_spec: WorldSpec, task: _Task) -> Array:
    X_BP = world_spec.X_BW @ world_spec.motion.X_WP(0.0)
    p, _ = task.at(0.0)
    q: Array = arm.ik(pitch_roll_target(X_BP[:3, :3] @ p + X_BP[:3, 3], 0.0, 0.0))[0]
    return q


def run_model_based(
    arm: Arm, setup: LpsDrawingSetup, task: _Task, progress: Progress | None = None
) -> dict[str, Series]:
    """(a): known palette pose, model IK, ruckig, PD; the truth arm draws."""
    world = World(arm, setup.world, _start_pose(arm, setup.world, task))

    def pose_at(t: float) -> Array:
        X_BP = world.X_BP(t)
        p, _ = task.at(t)
        return pitch_roll_target(X_BP[:3, :3] @ p + X_BP[:3, 3], 0.0, 0.0)

    targets = JointTargets(arm, pose_at, dt=world.dt)
    trace = _Trace()
    n = round(task.end / world.dt)
    for k in range(n):
        target = targets.advance()
        sp = world.loop.stream.update(target.q, target.v, target.a)
        out = world.servo.update(world.encoders(), sp.q, sp.v, sp.a)
        truth = world.step(out.tau)
        path, down = task.at(truth.t)
        trace.add(truth.t, truth.p_P, path, down, truth.normal_force)
        if progress is not None and k % 500 == 0:
            progress("model-based", k / n)
    return trace.arrays()


class SensorRun(NamedTuple):
    traces: dict[str, Series]  # the trace's columns and the Jacobian's figures per LPS sample
    stop: Trip | None  # the guard's stop, if it stopped the run


def run_sensor_based(
    arm: Arm, setup: LpsDrawingSetup, task: _Task, progress: Progress | None = None
) -> SensorRun:
    """(b): exploration, then the hybrid servo on the estimated Jacobian, under the guard: a
    sample past one of its limits stops the servo for good, lifts the pen and holds the arm."""
    ws, ex = setup.world, setup.exploration
    q0 = _start_pose(arm, ws, task)
    world = World(arm, ws, q0)
    servo = HybridServo(q0, arm.lower, arm.upper, setup.servo)
    guard = Guard(setup.guard)
    retreat: Retreat | None = None  # set when the guard trips: the reference from then on
    estimator = setup.estimator.build(np.zeros((3, 5)))
    analytic = setup.estimator.kind == "analytic"
    with_model = setup.estimator.kind.endswith("+model")
    prior_R: Array | None = None
    recent: deque[tuple[Array, Array]] = deque(maxlen=setup.estimator.stride + 1)
    moved_S: list[Array] = []  # [m] tip increments measured in S during the exploration
    moved_B: list[Array] = []  # [m] the same increments as the model predicts them in B
    palette = PaletteEstimator()
    R_SB = world.X_SB[:3, :3]  # for the truth comparison only, and the "analytic" option
    encoders: dict[int, Array] = {0: world.encoders()}
    amp, w = np.array(ex.amplitude), 2 * math.pi * np.array(ex.frequency_hz)
    period = 1.0 / ws.tip_lps.rate_hz
    f_star = setup.servo.force_setpoint
    trace = _Trace()
    j_t: list[float] = []
    j_err: list[float] = []
    j_cond: list[float] = []
    j_prior_err: list[float] = []  # the prior alone, R̂_SB·J_model(q): nan before it is fitted
    h = 1e-3  # [s] central difference of the moving path target

    def target_S(t: float) -> Array:
        X_SP = palette.pose(t) @ ws.X_RP
        p, _ = task.at(t)
        out: Array = X_SP[:3, :3] @ p + X_SP[:3, 3]
        return out

    n = round(task.end / world.dt)
    for k in range(n):
        t = world.t
        for sample in world.arrived():
            palette.update(sample.stamp, sample.X_SP @ inverse(ws.X_RP))
            q_s = encoders[round(sample.stamp / world.dt)]
            J_arm = arm.jacobian(q_s)[:3]  # the model's, in B: the prior's and the analytic's
            J_prior = None if prior_R is None else prior_R @ J_arm
            if with_model and isinstance(estimator, WindowedJacobian):
                estimator.set_prior(J_prior)
            # The guard judges the sample on the estimate from before it: an estimate that has
            # folded the sample in already explains part of a jump in it (Broyden had hidden
            # 12 % of a 2.5 mm one, windowed and RLS 1-2 %).
            J_before = estimator.J
            report = estimator.update(q_s, sample.p_S)
            if analytic:
                J_S = J_guard = R_SB @ J_arm
            else:
                J_S, J_guard = report.J, J_before
            J_true = R_SB @ world.truth.jacobian(q_s)
            j_t.append(sample.stamp)
            j_err.append(frobenius_error(J_S, J_true))
            j_prior_err.append(math.nan if J_prior is None else frobenius_error(J_prior, J_true))
            j_cond.append(report.condition)
            # The rotation is fitted for every estimator, so that the report can set the prior
            # alone beside whatever the estimator learns; only "+model" regresses towards it.
            if prior_R is None and t < ex.duration_s - ex.ramp_s:
                recent.append((q_s, sample.p_S))
                if len(recent) == recent.maxlen:
                    (qa, pa), (qb, pb) = recent[0], recent[-1]
                    moved_S.append(pb - pa)
                    moved_B.append(arm.jacobian(0.5 * (qa + qb))[:3] @ (qb - qa))
            elif prior_R is None:
                # The exploration's full swing is over: the rotation that best carries the
                # model's predicted tip increments onto the measured ones turns the model into S.
                prior_R = fit_rotation(np.array(moved_S).T, np.array(moved_B).T)
                if isinstance(estimator, ModelCorrectedJacobian):
                    estimator.set_model(_turned_model(arm, prior_R))
            if t < ex.duration_s or retreat is not None:
                continue
            path, down = task.at(sample.stamp)
            trip = guard.check(
                GuardInput(
                    t=sample.stamp,
                    q=q_s,
                    p_S=sample.p_S,
                    J_S=J_guard,
                    e_P=path - sample.p_P,
                    force=sample.normal_force,
                    pressing=down,
                )
            )
            if trip is not None:
                q_stop, _ = servo.reference(t)
                retreat = Retreat(q_stop, arm.jacobian(q_stop)[:3], t, setup.guard)
                _log.warning(
                    "sensor-based run stopped on the LPS sample of %.3f s: %s; the pen lifts "
                    "%g mm and the arm holds",
                    trip.t,
                    trip.reason,
                    1e3 * setup.guard.lift,
                )
                continue
            v_ff = (target_S(t + 0.5 * period + h) - target_S(t + 0.5 * period - h)) / (2 * h)
            servo.update(
                HybridInput(
                    t=t,
                    period=period,
                    J_S=J_S,
                    R_SP=sample.X_SP[:3, :3],
                    v_ff_S=v_ff,
                    e_P=path - sample.p_P,
                    force_error=f_star - sample.normal_force,
                    pressing=down,
                )
            )
        q_ref, v_ref = servo.reference(t) if retreat is None else retreat.reference(t)
        if t < ex.duration_s:
            ramp = min(1.0, t / ex.ramp_s, (ex.duration_s - t) / ex.ramp_s)
            q_ref = q_ref + ramp * amp * np.sin(w * t)
            v_ref = v_ref + ramp * amp * w * np.cos(w * t)
        out = world.servo.update(world.encoders(), q_ref, v_ref)
        truth = world.step(out.tau)
        encoders[world.ticks] = world.encoders()
        encoders.pop(world.ticks - 200, None)  # keep 0.2 s: far more than the LPS latency
        path, down = task.at(truth.t)
        trace.add(truth.t, truth.p_P, path, down, truth.normal_force)
        if progress is not None and k % 500 == 0:
            progress("sensor-based", k / n)
    result = trace.arrays()
    result["jacobian_t"] = np.array(j_t)
    result["jacobian_error"] = np.array(j_err)
    result["jacobian_condition"] = np.array(j_cond)
    result["jacobian_prior_error"] = np.array(j_prior_err)
    return SensorRun(result, guard.trip)


def _check_drawing_time(setup: LpsDrawingSetup, end: float) -> None:
    """The Jacobian's figures are over the LPS samples after 1 s, the prior's over those after
    its fit at the exploration's fade-out: the task [s] must end late enough for both to have
    some. The last samples reach the controller up to both sensors' latencies late, and an LPS
    period or two after the instant they measure."""
    ws, ex = setup.world, setup.exploration
    lag = ws.tip_lps.latency_s + ws.force.latency_s + 3.0 / ws.tip_lps.rate_hz
    need = max(1.0, ex.duration_s) + lag
    if end < need:
        raise ConfigError(
            f"the task ends at {end:g} s ([cell] start_s + duration_s), before {need:.3g} s: "
            f"the Jacobian's figures need LPS samples after 1 s and after the "
            f"{ex.duration_s:g} s [exploration] (its last reach the controller {lag:.3g} s "
            "late); lengthen [cell] duration_s or shorten [exploration] duration_s"
        )


def run_setup(setup: LpsDrawingSetup, progress: Progress | None = None) -> dict[str, Any]:
    """Both runs on one setup; the report's figures and the traces for plotting."""
    arm = load_arm(setup.robot)
    path = load_task(Path(setup.task)).timed()
    duration = path.duration if setup.duration_s is None else min(setup.duration_s, path.duration)
    depth = setup.servo.force_setpoint / setup.servo.stiffness_estimate
    task = _Task(path, setup.start_s, depth, setup.start_s + duration)
    _check_drawing_time(setup, task.end)
    started = time.perf_counter()
    model = run_model_based(arm, setup, task, progress)
    sensor, stop = run_sensor_based(arm, setup, task, progress)
    wall = time.perf_counter() - started
    f_star = setup.servo.force_setpoint
    fm = _figures(model, f_star, setup.settle_s)
    fs = _figures(sensor, f_star, setup.settle_s)
    jt, je, prior = sensor["jacobian_t"], sensor["jacobian_error"], sensor["jacobian_prior_error"]
    after = je[jt >= 1.0]
    # The prior exists from its fit at the exploration's fade-out (duration_s − ramp_s, 0.9 s in
    # the committed cell): its figures are over the samples after 1 s that have it, which a
    # longer exploration makes fewer (a 1.5 s one had made them NaN).
    prior_after = prior[(jt >= 1.0) & np.isfinite(prior)]
    report: dict[str, Any] = {
        "model_based_rms_mm": fm["rms_mm"],
        "model_based_max_mm": fm["max_mm"],
        "model_based_rms_3d_mm": fm["rms_3d_mm"],  # against the pressed target, height included
        "model_based_force_rms_n": fm["force_rms_n"],
        "model_based_contact_fraction": fm["contact_fraction"],
        "sensor_based_rms_mm": fs["rms_mm"],
        "sensor_based_max_mm": fs["max_mm"],
        "force_rms_n": fs["force_rms_n"],
        "force_max_n": fs["force_max_n"],
        "sensor_based_contact_fraction": fs["contact_fraction"],
        "force_setpoint_n": f_star,
        "estimator": setup.estimator.kind,
        "jacobian_error_at_1s": float(np.interp(1.0, jt, je)),
        # _check_drawing_time leaves samples after 1 s, and after the prior's fit, in every run.
        "jacobian_error_max_after_1s": float(after.max()),
        "jacobian_error_median_after_1s": float(np.median(after)),
        "jacobian_prior_error_max_after_1s": float(prior_after.max()),
        "jacobian_prior_error_median_after_1s": float(np.median(prior_after)),
        "stopped": None if stop is None else {"t_s": stop.t, "reason": stop.reason},
        "simulated_s": float(task.end),
        "wall_s": wall,
        "targets": {
            # NaN (nothing inked) compares false: no ink is no pass.
            "sensor_based_rms_mm <= 0.3": fs["rms_mm"] <= 0.3,
            f"sensor_based_contact_fraction >= {MIN_CONTACT_SHARE}": (
                fs["contact_fraction"] >= MIN_CONTACT_SHARE
            ),
            "jacobian_error_max_after_1s <= 0.05": bool(after.max() <= 0.05),
            "force_rms_n <= 0.2": fs["force_rms_n"] <= 0.2,
            "no guard stop": stop is None,
        },
    }
    return {"report": report, "model": model, "sensor": sensor}
