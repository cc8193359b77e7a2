"""The tracker calibration against known ground truth: the touch-off registration of the source,
the source pose and the receiver's mounting, the field correction and its gauge, the motion's
timing, and the file."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cellctl.calibration import (
    CollectionSpec,
    DistortionCorrection,
    FitSettings,
    Registration,
    RegistrationSpec,
    TrackerCalibration,
    calibrate_simulated_cell,
    calibrate_tracker,
    default_collection,
    load_calibration,
    plan_collection,
    plan_touches,
    registration_error_rms,
    save_calibration,
    touch_marks,
)
from cellctl.calibration.collect import _move_time_estimate, _tour
from cellctl.errors import ConfigError, UnreachableError
from cellctl.fixtureless import X_BS_DEFAULT, X_BW_DEFAULT
from cellctl.geometry import Array, inverse, rot_x, rot_z, rotation_angle, so3_exp, transform
from cellctl.robots import load_arm
from cellctl.sensors.tracker import SimulatedTracker, TrackerSpec

ARM = load_arm("crs-a255")
X_BS_TRUE = transform(rot_z(0.3) @ rot_x(0.05), X_BS_DEFAULT[:3, 3])  # turned: not the identity
X_TR_TRUE = transform(rot_x(0.1), [0.004, 0.015, -0.02])
SPEC = default_collection(X_BW_DEFAULT)


def _angle_deg(R_a: Array, R_b: Array) -> float:
    return float(np.degrees(rotation_angle(R_a.T @ R_b)))


class _KnownField(SimulatedTracker):
    """A tracker whose distortion is a known smooth field: a constant, a gradient and a
    quadratic in position [m], a constant and a gradient in the receiver-frame rotation."""

    def __init__(self, spec: TrackerSpec) -> None:
        super().__init__(spec)
        self.p0 = np.array([0.4e-3, -0.3e-3, 0.2e-3])  # [m]
        self.A = np.array([[2e-3, 1e-3, 0], [0, -1e-3, 2e-3], [1e-3, 0, 1e-3]])  # [m/m]
        self.w0 = np.radians([0.05, -0.08, 0.1])  # [rad]
        self.center = np.array([0.3, 0.25, 0.05])  # [m] in S

    def static_error(self, p_S: Array) -> tuple[Array, Array]:
        x = p_S - self.center
        dp = self.p0 + self.A @ x + 0.01 * np.array([x[0] * x[1], x[2] ** 2, x[0] ** 2])
        return dp, self.w0 + 0.02 * x


@pytest.mark.parametrize("method", ["registration", "tracker"])
def test_an_ideal_tracker_gives_the_source_and_the_mount_exactly(method: str) -> None:
    cal, report = calibrate_simulated_cell(
        ARM,
        TrackerSpec(distortion=False, jitter=False),
        X_BS_TRUE,
        X_BW_DEFAULT,
        X_TR_true=X_TR_TRUE,
        method=method,  # type: ignore[arg-type]
        registration=RegistrationSpec(touch_error_m=0.0),  # the touches read the encoders only
    )
    assert cal.method == report.method == method
    # Only the encoders' rounding is left: 0.005° on joints 1–3 (17 µm at the tool, measured
    # 0.021 mm and 0.003° on X_BS), 0.045° on the roll joint.
    assert report.X_BS_position_error_mm < 0.05
    assert report.X_BS_angle_error_deg < 0.01
    assert np.linalg.norm(cal.X_TR[:3, 3] - X_TR_TRUE[:3, 3]) < 0.05e-3
    assert _angle_deg(cal.X_TR[:3, :3], X_TR_TRUE[:3, :3]) < 0.02
    assert report.residual_rms_mm < 0.03 and report.residual_rigid_only_rms_mm < 0.03


def test_a_known_field_is_recovered_and_its_mean_goes_where_the_gauge_says() -> None:
    """The source's position takes the field's mean position error (seen from B), the mount's
    rotation its mean rotation error; the correction holds the rest. Exact encoders here, so
    that only the fit is tested."""
    tracker = _KnownField(TrackerSpec(distortion=False, jitter=False))
    q = plan_collection(ARM, SPEC).q
    X_BT = ARM.fk(q)
    X_SR_true = inverse(X_BS_TRUE) @ X_BT @ X_TR_TRUE
    X_SR = np.array([tracker.measure(0.0, X).X_SR for X in X_SR_true])
    cal = calibrate_tracker(X_BT, X_SR)
    assert cal.correction is not None
    errors = [tracker.static_error(X[:3, 3]) for X in X_SR_true]
    mean_dp = np.mean([e[0] for e in errors], axis=0)
    mean_dw = np.mean([e[1] for e in errors], axis=0)
    assert np.linalg.norm(mean_dp) > 0.4e-3 and np.degrees(np.linalg.norm(mean_dw)) > 0.1
    expected_t = X_BS_TRUE[:3, 3] - X_BS_TRUE[:3, :3] @ mean_dp
    # To microns: the gauge's mean is over the fitted stops only, not all of them here.
    assert np.linalg.norm(cal.X_BS[:3, 3] - expected_t) < 5e-6
    assert _angle_deg(cal.X_BS[:3, :3], X_BS_TRUE[:3, :3]) < 1e-4  # not in the gauge
    assert _angle_deg(cal.X_TR[:3, :3], X_TR_TRUE[:3, :3] @ so3_exp(mean_dw)) < 0.005
    # The correction is the field less a constant (the gauge's), at fresh points in the box.
    rng = np.random.default_rng(7)
    box = cal.correction.center + cal.correction.half_size * rng.uniform(-0.9, 0.9, (200, 3))
    fitted = np.hstack(cal.correction.error_at(box))
    true = np.array([np.concatenate(tracker.static_error(p)) for p in box])
    shape_fitted, shape_true = fitted - fitted.mean(0), true - true.mean(0)
    np.testing.assert_allclose(shape_fitted[:, :3], shape_true[:, :3], atol=5e-6)  # [m]
    # [rad]: rotations compose, not add (|δw|·|mean| ≈ 1e-5 here).
    np.testing.assert_allclose(shape_fitted[:, 3:], shape_true[:, 3:], atol=3e-5)
    constant = true.mean(0) - fitted.mean(0)  # the gauge's: the field's mean over the stops
    np.testing.assert_allclose(constant[:3], mean_dp, atol=1e-5)
    np.testing.assert_allclose(constant[3:], mean_dw, atol=5e-5)


def test_with_its_marks_the_source_is_absolute_and_the_correction_carries_the_mean() -> None:
    """The same known field, the marks touched exactly: X_BS is the true one (no gauge), and
    the correction's position part is the whole field, its mean included. The rotation's mean
    still goes into the mount (no mark tells it)."""
    tracker = _KnownField(TrackerSpec(distortion=False, jitter=False))
    q = plan_collection(ARM, SPEC).q
    X_BT = ARM.fk(q)
    X_SR_true = inverse(X_BS_TRUE) @ X_BT @ X_TR_TRUE
    X_SR = np.array([tracker.measure(0.0, X).X_SR for X in X_SR_true])
    spec = RegistrationSpec()
    marks_B = spec.marks @ X_BS_TRUE[:3, :3].T + X_BS_TRUE[:3, 3]
    cal = calibrate_tracker(X_BT, X_SR, registration=Registration(spec, marks_B))
    assert cal.correction is not None and cal.method == "registration"
    assert np.linalg.norm(cal.X_BS[:3, 3] - X_BS_TRUE[:3, 3]) < 2e-6  # the tracker alone: 0.5 mm
    assert _angle_deg(cal.X_BS[:3, :3], X_BS_TRUE[:3, :3]) < 1e-4
    mean_dw = np.mean([tracker.static_error(X[:3, 3])[1] for X in X_SR_true], axis=0)
    assert _angle_deg(cal.X_TR[:3, :3], X_TR_TRUE[:3, :3] @ so3_exp(mean_dw)) < 0.005
    rng = np.random.default_rng(7)
    box = cal.correction.center + cal.correction.half_size * rng.uniform(-0.9, 0.9, (200, 3))
    true = np.array([tracker.static_error(p)[0] for p in box])
    fitted, _ = cal.correction.error_at(box + true)  # where the tracker reads those points
    assert np.linalg.norm(true.mean(0)) > 0.4e-3
    np.testing.assert_allclose(fitted, true, atol=1e-6)  # [m], the mean and all


def test_the_touches_seat_the_tip_on_each_mark_and_are_timed_at_the_arms_limits() -> None:
    spec = RegistrationSpec()
    q_next = plan_collection(ARM, dataclasses.replace(SPEC, stops=30)).q[0]
    plan = plan_touches(ARM, spec, X_BS_TRUE, q_next=q_next)
    assert sorted(plan.order) == [0, 1, 2]
    marks_B = spec.marks @ X_BS_TRUE[:3, :3].T + X_BS_TRUE[:3, 3]
    X_touch, X_above = ARM.fk(plan.q_touch), ARM.fk(plan.q_approach)
    np.testing.assert_allclose(X_touch[:, :3, 3], marks_B[list(plan.order)], atol=1e-9)
    np.testing.assert_allclose(X_touch[:, :3, 2], [[0.0, 0.0, -1.0]] * 3, atol=1e-9)  # down
    np.testing.assert_allclose(
        X_above[:, :3, 3] - X_touch[:, :3, 3], [[0.0, 0.0, spec.approach_m]] * 3, atol=1e-9
    )
    joints = ARM.description.joints
    v = np.array([j.max_velocity for j in joints])
    a = np.array([j.max_acceleration for j in joints])
    legs = [*itertools.pairwise(plan.q_approach), (plan.q_approach[-1], q_next)]
    times = [*plan.move_s, plan.onward_s]
    for (q0, q1), t in zip(legs, times, strict=True):
        dq = np.abs(q1 - q0)
        assert t >= max((2.0 * np.sqrt(dq / a)).max(), (dq / v).max()) - 1e-9
    assert plan.touch_s == pytest.approx(spec.settle_s + spec.approach_m / 0.01 + spec.dwell_s)
    expected = sum(times) + plan.retract_s.sum() + 3 * plan.touch_s
    assert plan.motion_seconds == pytest.approx(expected)
    assert 2.0 < plan.motion_seconds < 6.0  # measured 4.0 s on the default cell


def test_registration_recovers_the_source_within_its_touch_noise_bound() -> None:
    """Kabsch on the touched marks alone, a turned source, eight seeds: each error within 3×
    the first-order RMS of `registration_error_rms` (0.066 mm, 0.092° for 0.05 mm per axis),
    and their RMS near it (the noise is what the bound assumes); without the touch error, the
    encoders' rounding only."""
    spec = RegistrationSpec()
    plan = plan_touches(ARM, spec, X_BS_TRUE)
    rms_m, rms_rad = registration_error_rms(spec)
    assert rms_m == pytest.approx(0.066e-3, abs=0.002e-3)
    assert np.degrees(rms_rad) == pytest.approx(0.092, abs=0.002)
    dt, dr = [], []
    for seed in range(8):
        X = touch_marks(ARM, spec, plan, seed=seed).X_BS
        dt.append(float(np.linalg.norm(X[:3, 3] - X_BS_TRUE[:3, 3])))
        dr.append(np.radians(_angle_deg(X[:3, :3], X_BS_TRUE[:3, :3])))
    assert max(dt) < 3.0 * rms_m and max(dr) < 3.0 * rms_rad
    assert 0.5 < np.sqrt(np.mean(np.square(dt))) / rms_m < 1.6
    assert 0.5 < np.sqrt(np.mean(np.square(dr))) / rms_rad < 1.6
    exact = touch_marks(ARM, dataclasses.replace(spec, touch_error_m=0.0), plan)
    assert np.linalg.norm(exact.X_BS[:3, 3] - X_BS_TRUE[:3, 3]) < 0.03e-3
    assert _angle_deg(exact.X_BS[:3, :3], X_BS_TRUE[:3, :3]) < 0.03
    assert exact.residual_mm < 0.03


@pytest.mark.parametrize("seed", [0, 1, 7])
def test_the_default_cell_meets_the_issue_targets(seed: int) -> None:
    """The issue: X_BS to ≤ 1 mm and ≤ 0.2°, ≤ 0.25 mm RMS of distortion left, ≤ 60 s of
    motion; on the seeds whose field mean put the tracker alone over 1 mm (1.04, 1.14, 1.07).
    With the marks X_BS is within the touches' noise (measured 0.03–0.07 mm)."""
    _, report = calibrate_simulated_cell(
        ARM,
        TrackerSpec(seed=seed),
        X_BS_DEFAULT,
        X_BW_DEFAULT,
        collection=default_collection(X_BW_DEFAULT, seed=seed),
    )
    assert report.method == "registration"
    assert report.distortion_mean_mm > 1.0  # what the tracker alone would be off by
    assert report.X_BS_position_error_mm < 1.0 and report.X_BS_position_error_mm < 0.2
    assert report.X_BS_angle_error_deg < 0.2 and report.X_BS_angle_error_deg < 0.02
    assert report.residual_rms_mm < 0.25
    assert report.volume_position_error_rms_mm < 0.25
    assert report.motion_seconds < 60.0
    assert report.registration_motion_seconds is not None
    assert report.motion_seconds == pytest.approx(
        report.collection_motion_seconds + report.registration_motion_seconds
    )
    assert report.registration_residual_mm is not None and report.registration_residual_mm < 0.2


def test_marks_out_of_reach_or_badly_placed_are_refused() -> None:
    far = transform(np.eye(3), [1.5, 0.0, 0.0])
    with pytest.raises(UnreachableError, match="registration mark 0 at"):
        plan_touches(ARM, RegistrationSpec(), far)
    with pytest.raises(ValueError, match=r"\(nearly\) on a line"):
        RegistrationSpec(marks_S=((0.0, 0.0, 0.03), (0.05, 0.0, 0.03), (0.1, 0.001, 0.03)))
    with pytest.raises(ValueError, match="≥ 3 points"):
        RegistrationSpec(marks_S=((0.0, 0.0, 0.03), (0.05, 0.0, 0.03)))
    with pytest.raises(ValueError, match="approach_m must be > 0"):
        RegistrationSpec(approach_m=0.0)
    with pytest.raises(ValueError, match="valid: registration, tracker"):
        calibrate_simulated_cell(
            ARM,
            TrackerSpec(),
            X_BS_DEFAULT,
            X_BW_DEFAULT,
            method="touch",  # type: ignore[arg-type]
        )


def test_the_tracker_alone_gets_the_source_as_far_as_the_gauge_allows() -> None:
    """Fastrak-like distortion and jitter, the default 90 stops, no registration: X_BS's angle,
    the leftover residual and the motion time within the targets; X_BS's position as good as
    the gauge allows (its error is the true field's mean over the volume, to a few hundredths
    of a mm)."""
    _, report = calibrate_simulated_cell(
        ARM, TrackerSpec(seed=2), X_BS_DEFAULT, X_BW_DEFAULT, method="tracker"
    )
    assert report.method == "tracker" and report.registration_residual_mm is None
    assert report.motion_seconds == report.collection_motion_seconds
    assert report.X_BS_angle_error_deg < 0.2
    assert report.X_BS_gauge_error_mm < 0.1
    assert report.X_BS_position_error_mm == pytest.approx(report.distortion_mean_mm, abs=0.1)
    assert report.residual_rms_mm < 0.25
    assert report.residual_rms_mm < 0.5 * report.residual_rigid_only_rms_mm
    assert report.volume_position_error_rms_mm < 0.25
    assert report.motion_seconds < 60.0
    assert report.stops == 90 and report.held_out == 22


def test_the_motion_time_is_the_moves_at_the_arms_limits_plus_settle_and_dwell() -> None:
    plan = plan_collection(ARM, dataclasses.replace(SPEC, stops=30))
    joints = ARM.description.joints
    v = np.array([j.max_velocity for j in joints])
    a = np.array([j.max_acceleration for j in joints])
    dq = np.abs(np.diff(plan.q, axis=0))
    # No move beats a jerk-free bang-bang on its slowest joint, nor the velocity limit.
    assert np.all(plan.move_s >= (2.0 * np.sqrt(dq / a)).max(axis=1) - 1e-9)
    assert np.all(plan.move_s >= (dq / v).max(axis=1) - 1e-9)
    expected = plan.move_s.sum() + 30 * (SPEC.settle_s + SPEC.dwell_s)
    assert plan.motion_seconds == pytest.approx(expected)


def test_the_tour_is_shorter_than_the_stops_in_sampled_order() -> None:
    plan = plan_collection(ARM, dataclasses.replace(SPEC, stops=40))
    joints = ARM.description.joints
    limits = [
        np.array([getattr(j, n) for j in joints])
        for n in ("max_velocity", "max_acceleration", "max_jerk")
    ]
    cost = _move_time_estimate(plan.q[:, None, :] - plan.q[None, :, :], *limits)
    shuffled = np.random.default_rng(0).permutation(40)
    tour = _tour(cost)
    assert sorted(tour) == list(range(40))
    path = sum(cost[i, k] for i, k in itertools.pairwise(tour))
    random = sum(cost[i, k] for i, k in itertools.pairwise(shuffled))
    assert path < 0.75 * random  # measured 0.65: every move pays the jerk ramps


def test_too_few_stops_are_refused() -> None:
    X = np.tile(np.eye(4), (30, 1, 1))
    with pytest.raises(ValueError, match="cannot fit and check a 20-term"):
        calibrate_tracker(X, X)
    with pytest.raises(ValueError, match="holdout"):
        FitSettings(holdout=0.0)
    with pytest.raises(ValueError, match="stops"):
        CollectionSpec(center_B=(0.4, 0.0, 0.1), stops=0)


def test_beyond_its_box_the_correction_is_held_at_the_surface() -> None:
    rng = np.random.default_rng(1)
    c = DistortionCorrection(
        center=np.array([0.3, 0.2, 0.1]),
        half_size=np.array([0.1, 0.1, 0.05]),
        degree=3,
        position_coefs=rng.normal(size=(20, 3)) * 1e-4,
        angle_coefs=rng.normal(size=(20, 3)) * 1e-4,
    )
    outside = transform(np.eye(3), [0.6, 0.2, 0.1])
    held = transform(np.eye(3), [0.4, 0.2, 0.1])
    np.testing.assert_allclose(c.correct(outside)[:3, :3], c.correct(held)[:3, :3], atol=1e-15)
    assert not c.contains(outside[:3, 3]) and c.contains(np.array([0.3999, 0.2, 0.1]))


# -- the file ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def calibration() -> TrackerCalibration:
    cal, _ = calibrate_simulated_cell(
        ARM, TrackerSpec(seed=1), X_BS_TRUE, X_BW_DEFAULT, X_TR_true=X_TR_TRUE
    )
    return dataclasses.replace(cal, source="test cell")


def test_a_calibration_file_round_trips(calibration: TrackerCalibration, tmp_path: Path) -> None:
    path = save_calibration(calibration, tmp_path / "tracker.json")
    back = load_calibration(path)
    np.testing.assert_allclose(back.X_BS, calibration.X_BS, atol=1e-15)
    np.testing.assert_allclose(back.X_TR, calibration.X_TR, atol=1e-15)
    assert back.correction is not None and calibration.correction is not None
    for name in ("center", "half_size", "position_coefs", "angle_coefs"):
        np.testing.assert_array_equal(
            getattr(back.correction, name), getattr(calibration.correction, name)
        )
    assert back.correction.degree == calibration.correction.degree
    assert back.residuals == calibration.residuals
    assert (back.stops, back.held_out) == (calibration.stops, calibration.held_out)
    assert back.fit == calibration.fit and back.collection == calibration.collection
    assert back.motion_seconds == calibration.motion_seconds
    assert back.source == "test cell"
    assert back.registration is not None and calibration.registration is not None
    assert back.method == "registration"
    assert back.registration.spec == calibration.registration.spec
    np.testing.assert_array_equal(back.registration.touched_B, calibration.registration.touched_B)
    assert back.registration.motion_seconds == calibration.registration.motion_seconds
    assert back.registration.residual_mm == calibration.registration.residual_mm
    X = transform(rot_z(0.4), [0.35, 0.3, 0.06])
    np.testing.assert_allclose(back.correct(X), calibration.correct(X), atol=1e-15)
    assert not list(tmp_path.glob("*.tmp"))  # written atomically
    bare = dataclasses.replace(
        calibration, correction=None, collection=None, motion_seconds=None, registration=None
    )
    back = load_calibration(save_calibration(bare, tmp_path / "rigid.json"))
    assert back.correction is None and back.collection is None and back.motion_seconds is None
    assert back.registration is None and back.method == "tracker"
    np.testing.assert_array_equal(back.correct(X), X)


def test_a_version_1_file_is_still_read(calibration: TrackerCalibration, tmp_path: Path) -> None:
    """Version 1 (before the registration) is what a tracker-only calibration wrote; it reads
    as one. A version 1 file that has a registration is not one."""
    doc = json.loads(save_calibration(calibration, tmp_path / "v2.json").read_text())
    assert doc["version"] == 2 and doc["registration"] is not None
    old = tmp_path / "v1.json"
    old.write_text(json.dumps(_mutated(_mutated(doc, ("registration",), _DELETE), ("version",), 1)))
    back = load_calibration(old)
    assert back.registration is None and back.method == "tracker"
    np.testing.assert_allclose(back.X_BS, calibration.X_BS, atol=1e-15)
    old.write_text(json.dumps(_mutated(doc, ("version",), 1)))
    with pytest.raises(ConfigError, match=f"{old}: registration: not in a version 1 file"):
        load_calibration(old)


def _mutated(doc: dict[str, Any], path: tuple[str, ...], value: object) -> dict[str, Any]:
    out: dict[str, Any] = json.loads(json.dumps(doc))
    target = out
    for key in path[:-1]:
        target = target[key]
    if value is _DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return out


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (("X_BS",), _DELETE, "X_BS: missing"),
        (("version",), 3, "version 3: this cellctl reads versions 1, 2"),
        (("kind",), "a robot", "kind"),
        (("X_BS", "quaternion_xyzw"), [0.0, 0.0, 0.0, 0.5], r"X_BS.quaternion_xyzw: not a unit"),
        (("X_TR", "xyz_m"), [0.0, 0.1], r"X_TR.xyz_m: need numbers of shape \(3,\)"),
        (("correction", "position_coefs_m"), [[0.0, 0.0, 0.0]], "correction.position_coefs_m"),
        (("correction", "degree"), 2, "correction.monomials: not the 10 monomials of degree 2"),
        (("correction", "half_size_m"), [0.1, 0.0, 0.1], "correction.half_size_m: must be > 0"),
        (("residuals", "position_rms_mm"), "small", "residuals.position_rms_mm: need a finite"),
        (("collection", "stops"), 9.5, "collection.stops: need an integer"),
        (("collection", "speed"), 1.0, "collection.speed: unknown"),
        (("fit", "holdout"), 0.9, "fit: FitSettings.holdout"),
        (("comment",), "hello", r"unknown key\(s\) comment"),
        (("registration", "touched_B_m"), [[0.0, 0.0, 0.0]], r"touched_B_m: need .* \(3, 3\)"),
        (("registration", "marks_S_m"), [[0.0, 0.0, 0.0]], "registration.marks_S_m: need ≥ 3"),
        (("registration", "approach_m"), 0.0, "registration: RegistrationSpec.approach_m"),
        (("registration", "dwell_s"), _DELETE, "registration.dwell_s: missing"),
        (("registration", "colour"), "red", "registration.colour: unknown"),
        (("registration",), [1, 2], "registration: need a table"),
    ],
)
def test_a_malformed_file_is_refused_naming_the_file_and_the_key(
    calibration: TrackerCalibration,
    tmp_path: Path,
    path: tuple[str, ...],
    value: object,
    message: str,
) -> None:
    good = save_calibration(calibration, tmp_path / "good.json")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_mutated(json.loads(good.read_text()), path, value)))
    with pytest.raises(ConfigError, match=message) as info:
        load_calibration(bad)
    assert str(bad) in str(info.value)


def test_a_file_that_is_not_json_or_not_there_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"kind": ')
    with pytest.raises(ConfigError, match=f"{bad}: not JSON"):
        load_calibration(bad)
    bad.write_text('{"kind": "cellctl tracker calibration", "version": 1, "motion_seconds": NaN}')
    with pytest.raises(ConfigError, match="residuals: missing"):
        load_calibration(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_calibration(tmp_path / "absent.json")


def test_a_not_finite_number_is_refused(calibration: TrackerCalibration, tmp_path: Path) -> None:
    good = save_calibration(calibration, tmp_path / "good.json")
    bad = tmp_path / "bad.json"
    bad.write_text(
        good.read_text().replace('"motion_seconds": ', '"motion_seconds": NaN, "x": ', 1)
    )
    with pytest.raises(ConfigError, match="unknown key"):
        load_calibration(bad)
    doc = json.loads(good.read_text())
    text = json.dumps(doc).replace(
        f'"motion_seconds": {doc["motion_seconds"]}', '"motion_seconds": NaN'
    )
    bad.write_text(text)
    with pytest.raises(ConfigError, match="motion_seconds: need a finite number"):
        load_calibration(bad)
    assert math.isfinite(load_calibration(good).motion_seconds or 0.0)
