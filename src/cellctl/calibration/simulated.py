"""Calibrating a simulated cell's tracker end to end: touch the marks on the source's housing
(the registration; skipped with method="tracker"), plan the stop-and-go motion, collect it with
the simulated tracker on the tool, fit, and measure the result against the world's truth
(which the fit never sees: the truth only makes the tracker's readings and the touches, and
the report).

What the report measures (all against the hidden truth unless said):

- X_BS_position_error_mm, X_BS_angle_error_deg: the fitted source pose against the true one.
  With the tracker alone its position cannot be better than the true distortion's mean over
  the volume (`distortion_mean_mm`, see `calibration.fit`: the gauge); X_BS_gauge_error_mm is
  the error against the truth moved by that mean, the tracker-only method's own error. With
  the registration, X_BS_position_error_mm is the method's own error.
- registration_*: the marks alone (Kabsch) against the truth, their RMS residual, the touches'
  motion time.
- residual_rms_mm / _deg: the held-out stops after the correction (a real cell has this too).
- volume_position_error_rms_mm / volume_angle_error_rms_deg: a level receiver (as on the
  palette) at random places and headings in the box, read without jitter, through X_BS and the
  correction, against its true pose in B: what the cell is left with. The angle includes the
  distortion's mean rotation, which the calibration cannot see (it goes into X_TR).
- motion_seconds: the touches' (`calibration.registration`) and the collection's moves,
  settling and dwell (`calibration.collect`); collection_motion_seconds the latter alone.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, NamedTuple, get_args

import numpy as np

from cellctl.calibration.collect import (
    CollectionPlan,
    CollectionSpec,
    collect_samples,
    plan_collection,
)
from cellctl.calibration.fit import calibrate_tracker
from cellctl.calibration.registration import (
    Registration,
    RegistrationSpec,
    plan_touches,
    touch_marks,
)
from cellctl.calibration.tracker import FitSettings, TrackerCalibration
from cellctl.geometry import Array, inverse, rot_z, rotation_angle, so3_log, transform
from cellctl.robots import Arm
from cellctl.sensors.tracker import SimulatedTracker, TrackerSpec

Method = Literal["registration", "tracker"]
METHODS: tuple[str, ...] = get_args(Method)
X_TR_DEFAULT = transform(np.eye(3), [0.0, 0.015, -0.02])  # [m] receiver on the tool (simulated)
WORKING_LIFT_M = 0.04  # [m] the default box sits this far above the plotter frame W


class CalibrationReport(NamedTuple):
    """What a calibration is worth. The *_error_* fields compare with the simulated world's
    truth, hidden from the fit; the residuals are what a real cell can measure itself."""

    X_BS_position_error_mm: float  # [mm] |t_BS − t_BS,true|
    X_BS_angle_error_deg: float  # [deg] angle of R_BS,true⁻¹·R_BS
    X_BS_gauge_error_mm: float  # [mm] against t_BS,true − R_BS,true·(the distortion's mean)
    distortion_mean_mm: float  # [mm] |the true position distortion's mean over the stops|
    distortion_mean_deg: float  # [deg] |its rotation error's mean| (goes into X_TR: the gauge)
    residual_rms_mm: float  # [mm] held-out stops, after the correction
    residual_rms_deg: float  # [deg]
    residual_rigid_only_rms_mm: float  # [mm] held-out stops, a rigid fit alone
    volume_position_error_rms_mm: float  # [mm] a level receiver over the box: X_BS·D⁻¹ vs truth
    volume_angle_error_rms_deg: float  # [deg] ... its orientation
    motion_seconds: float  # [s] all of it: the touches (if any) and the collection
    stops: int
    held_out: int
    method: str = "tracker"  # "registration": X_BS's position from the touched marks
    collection_motion_seconds: float = 0.0  # [s] the collection's moves, settling and dwell
    registration_motion_seconds: float | None = None  # [s] the touches and the move onwards
    registration_residual_mm: float | None = None  # [mm] RMS over the marks after Kabsch
    registration_X_BS_position_error_mm: float | None = None  # [mm] Kabsch alone vs truth
    registration_X_BS_angle_error_deg: float | None = None  # [deg]


def default_collection(X_BW: Array, **changes: object) -> CollectionSpec:
    """The palette's working volume: a box about the plotter frame's origin."""
    center = X_BW[:3, 3] + np.array([0.0, 0.0, WORKING_LIFT_M])
    spec = CollectionSpec(center_B=(float(center[0]), float(center[1]), float(center[2])))
    return dataclasses.replace(spec, **changes)  # type: ignore[arg-type]


def calibrate_simulated_cell(
    arm: Arm,
    tracker_spec: TrackerSpec,
    X_BS_true: Array,
    X_BW: Array,
    *,
    X_TR_true: Array | None = None,
    collection: CollectionSpec | None = None,
    fit: FitSettings | None = None,
    method: Method = "registration",
    registration: RegistrationSpec | None = None,
    progress: bool = False,
) -> tuple[TrackerCalibration, CalibrationReport]:
    """Calibrate the simulated tracker (`tracker_spec`, its source at X_BS_true in the robot
    base, the receiver at X_TR_true on the tool) from a stop-and-go motion over `collection`
    (default: the working volume above the plotter frame X_BW), and report.

    `method`: "registration" (default) first touches the marks on the source's housing
    (`registration`, default `RegistrationSpec()`; planned on X_BS_true, the cell's layout, and
    seeded with the collection's seed) and takes X_BS's position from them; "tracker" uses the
    tracker alone (X_BS in the zero-mean gauge, off by the field's mean)."""
    if method not in METHODS:
        raise ValueError(f"calibration method {method!r}; valid: {', '.join(METHODS)}")
    X_TR = X_TR_DEFAULT if X_TR_true is None else np.asarray(X_TR_true, dtype=float)
    spec = collection or default_collection(X_BW)
    plan = plan_collection(arm, spec)
    reg: Registration | None = None
    if method == "registration":
        reg_spec = registration or RegistrationSpec()
        touches = plan_touches(arm, reg_spec, X_BS_true, q_next=plan.q[0])
        reg = touch_marks(arm, reg_spec, touches, seed=spec.seed)
    tracker = SimulatedTracker(tracker_spec)
    X_BT, X_SR = collect_samples(arm, tracker, plan, X_BS=X_BS_true, X_TR=X_TR, progress=progress)
    cal = calibrate_tracker(
        X_BT,
        X_SR,
        settings=fit,
        collection=spec,
        motion_seconds=plan.motion_seconds,
        registration=reg,
    )
    return cal, _report(
        cal,
        arm,
        tracker,
        plan,
        X_BS_true=X_BS_true,
        X_TR_true=X_TR,
        spec=spec,
    )


def _report(
    cal: TrackerCalibration,
    arm: Arm,
    tracker: SimulatedTracker,
    plan: CollectionPlan,
    *,
    X_BS_true: Array,
    X_TR_true: Array,
    spec: CollectionSpec,
) -> CalibrationReport:
    dX = inverse(X_BS_true) @ cal.X_BS
    X_SB = inverse(X_BS_true)
    p_true = (X_SB @ arm.fk(plan.q) @ X_TR_true)[:, :3, 3]
    errors = [tracker.static_error(p) for p in p_true]
    mean_dp = np.mean([e[0] for e in errors], axis=0)
    mean_dw = np.mean([e[1] for e in errors], axis=0)
    # A level receiver (the palette's), anywhere in the box and any yaw, read without jitter.
    steady = SimulatedTracker(dataclasses.replace(tracker.spec, jitter=False))
    rng = np.random.default_rng(spec.seed + 1)
    c, h = np.asarray(spec.center_B), np.asarray(spec.half_size)
    dp_v, dw_v = [], []
    points, yaws = c + h * rng.uniform(-1, 1, (400, 3)), rng.uniform(-np.pi, np.pi, 400)
    for p_B, yaw in zip(points, yaws, strict=True):
        X_BR = transform(rot_z(float(yaw)), p_B)
        X_BR_est = cal.X_BS @ cal.correct(steady.measure(0.0, X_SB @ X_BR).X_SR)
        dp_v.append(X_BR_est[:3, 3] - X_BR[:3, 3])
        dw_v.append(so3_log(X_BR[:3, :3].T @ X_BR_est[:3, :3]))
    r = cal.residuals
    reg = cal.registration
    dR = None if reg is None else inverse(X_BS_true) @ reg.X_BS
    return CalibrationReport(
        X_BS_position_error_mm=1e3 * float(np.linalg.norm(dX[:3, 3])),
        X_BS_angle_error_deg=float(np.degrees(rotation_angle(dX[:3, :3]))),
        X_BS_gauge_error_mm=1e3
        * float(np.linalg.norm(cal.X_BS[:3, 3] - X_BS_true[:3, 3] + X_BS_true[:3, :3] @ mean_dp)),
        distortion_mean_mm=1e3 * float(np.linalg.norm(mean_dp)),
        distortion_mean_deg=float(np.degrees(np.linalg.norm(mean_dw))),
        residual_rms_mm=r.position_mm,
        residual_rms_deg=r.angle_deg,
        residual_rigid_only_rms_mm=r.rigid_position_mm,
        volume_position_error_rms_mm=1e3 * _rms(np.array(dp_v)),
        volume_angle_error_rms_deg=float(np.degrees(_rms(np.array(dw_v)))),
        motion_seconds=float(cal.motion_seconds or 0.0),
        stops=cal.stops,
        held_out=cal.held_out,
        method=cal.method,
        collection_motion_seconds=plan.motion_seconds,
        registration_motion_seconds=None if reg is None else reg.motion_seconds,
        registration_residual_mm=None if reg is None else reg.residual_mm,
        registration_X_BS_position_error_mm=None
        if dR is None
        else 1e3 * float(np.linalg.norm(dR[:3, 3])),
        registration_X_BS_angle_error_deg=None
        if dR is None
        else float(np.degrees(rotation_angle(dR[:3, :3]))),
    )


def _rms(v: Array) -> float:
    return float(np.sqrt(np.mean(np.sum(v**2, axis=1))))
