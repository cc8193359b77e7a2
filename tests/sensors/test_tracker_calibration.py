"""The tracker calibration against known ground truth: the source pose and the receiver's
mounting, the field correction and its gauge, the motion's timing, and the file."""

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
    TrackerCalibration,
    calibrate_simulated_cell,
    calibrate_tracker,
    default_collection,
    load_calibration,
    plan_collection,
    save_calibration,
)
from cellctl.calibration.collect import _move_time_estimate, _tour
from cellctl.errors import ConfigError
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


def test_an_ideal_tracker_gives_the_source_and_the_mount_exactly() -> None:
    cal, report = calibrate_simulated_cell(
        ARM,
        TrackerSpec(distortion=False, jitter=False),
        X_BS_TRUE,
        X_BW_DEFAULT,
        X_TR_true=X_TR_TRUE,
    )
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


def test_the_simulated_cell_meets_the_issue_targets() -> None:
    """Fastrak-like distortion and jitter, the default 90 stops: X_BS's angle, the leftover
    residual and the motion time within the targets; X_BS's position as good as the gauge
    allows (its error is the true field's mean over the volume, to a few hundredths of a mm)."""
    _, report = calibrate_simulated_cell(ARM, TrackerSpec(seed=2), X_BS_DEFAULT, X_BW_DEFAULT)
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
    assert not c.contains(outside[:3, 3]) and c.contains([0.3999, 0.2, 0.1])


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
    X = transform(rot_z(0.4), [0.35, 0.3, 0.06])
    np.testing.assert_allclose(back.correct(X), calibration.correct(X), atol=1e-15)
    assert not list(tmp_path.glob("*.tmp"))  # written atomically
    bare = dataclasses.replace(calibration, correction=None, collection=None, motion_seconds=None)
    back = load_calibration(save_calibration(bare, tmp_path / "rigid.json"))
    assert back.correction is None and back.collection is None and back.motion_seconds is None
    np.testing.assert_array_equal(back.correct(X), X)


def _mutated(doc: dict[str, Any], path: tuple[str, ...], value: object) -> dict[str, Any]:
    out = json.loads(json.dumps(doc))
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
        (("version",), 2, "version 2: this cellctl reads version 1"),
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
