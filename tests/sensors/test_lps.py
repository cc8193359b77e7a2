"""The simulated LPS against ground truth: exact without noise, point noise as specified and
propagated through the three-point fit, scale and bias, latency, occlusion bursts, and the
palette estimator fed by it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellctl.errors import ConfigError
from cellctl.estimation.palette import EstimatorSpec, PaletteEstimator
from cellctl.geometry import Array, rot_z, rotation_angle, so3_exp, transform
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.sensors.lps import LpsSpec, SimulatedLps, kabsch
from cellctl.sensors.tracker import SimulatedTracker, TrackerSample

X_SR = transform(so3_exp([0.2, -0.1, 0.7]), [0.6, -0.2, 0.1])  # [m] a receiver in view


def _errors(samples: list[TrackerSample], X_true: Array) -> tuple[Array, Array]:
    """Position [m] and rotation-angle [rad] errors of each sample."""
    dp = np.array([np.linalg.norm(s.X_SR[:3, 3] - X_true[:3, 3]) for s in samples])
    da = np.array([rotation_angle(X_true[:3, :3].T @ s.X_SR[:3, :3]) for s in samples])
    return dp, da


def _poses() -> st.SearchStrategy[Array]:
    coord = st.floats(-1.0, 1.0)
    vec = st.tuples(coord, coord, coord)
    return st.builds(lambda w, p: transform(so3_exp(np.array(w) * 3.0), p), vec, vec)


@settings(max_examples=60, deadline=None)
@given(_poses())
def test_without_noise_the_pose_is_exact(X: Array) -> None:
    sample = SimulatedLps(LpsSpec(noise=False)).measure(1.0, X)
    assert sample is not None
    np.testing.assert_allclose(sample.X_SR, X, atol=1e-12)
    assert np.linalg.det(sample.X_SR[:3, :3]) == pytest.approx(1.0)


def test_kabsch_recovers_a_rigid_motion_of_a_planar_set() -> None:
    a = np.array(LpsSpec().reflectors_R)
    R, t = so3_exp([2.0, -1.0, 0.5]), np.array([0.1, 0.2, 0.3])
    R_fit, t_fit = kabsch(a, a @ R.T + t)
    np.testing.assert_allclose(R_fit, R, atol=1e-12)
    np.testing.assert_allclose(t_fit, t, atol=1e-12)


def test_the_point_noise_is_as_specified_and_propagates_through_the_fit() -> None:
    spec = LpsSpec(noise_point_m=0.04e-3, seed=3)
    lps = SimulatedLps(spec)
    points = np.array([lps.points_S(X_SR) for _ in range(4000)])
    exact = lps.reflectors_R @ X_SR[:3, :3].T + X_SR[:3, 3]
    point_rms = np.sqrt(np.mean(np.sum((points - exact) ** 2, axis=2)))
    assert point_rms == pytest.approx(0.04e-3, rel=0.05)

    samples = [lps.measure(k * lps.period, X_SR) for k in range(4000)]
    dp, da = _errors([s for s in samples if s is not None], X_SR)
    # Origin at the reflectors' centroid: the mean of three points, σ/√3. Orientation from a
    # triangle of circumradius r: σ·√5 / (3r) (one in-plane and two tilt components).
    sigma, r = spec.noise_point_m, 0.08
    assert np.sqrt(np.mean(dp**2)) == pytest.approx(sigma / math.sqrt(3), rel=0.1)
    assert np.sqrt(np.mean(da**2)) == pytest.approx(sigma * math.sqrt(5) / (3 * r), rel=0.1)


def test_samples_arrive_after_the_latency_at_the_rate() -> None:
    lps = SimulatedLps(LpsSpec(rate_hz=60.0, latency_s=0.004))
    assert lps.period == pytest.approx(1 / 60) and lps.spec.rate_hz == 60.0
    sample = lps.measure(2.5, X_SR)
    assert sample is not None
    assert sample.stamp == 2.5 and sample.available == pytest.approx(2.504)


def test_scale_and_bias_shift_the_position_not_the_orientation() -> None:
    spec = LpsSpec(noise=False, scale_error=50e-6, bias_S=(0.1e-3, -0.2e-3, 0.05e-3))
    sample = SimulatedLps(spec).measure(0.0, X_SR)
    assert sample is not None
    expected = (1 + 50e-6) * X_SR[:3, 3] + np.array(spec.bias_S)
    np.testing.assert_allclose(sample.X_SR[:3, 3], expected, atol=1e-12)
    np.testing.assert_allclose(sample.X_SR[:3, :3], X_SR[:3, :3], atol=1e-12)


def test_occlusions_lose_samples_in_bursts_of_the_specified_share_and_length() -> None:
    spec = LpsSpec(dropout_fraction=0.1, dropout_mean_samples=8.0, seed=11)
    lps = SimulatedLps(spec)
    n = 40_000
    seen = [lps.measure(k * lps.period, X_SR) is not None for k in range(n)]
    lost = n - sum(seen)
    assert lps.lost == lost
    assert lost / n == pytest.approx(0.1, rel=0.15)
    bursts = [len(b) for b in "".join("." if s else "x" for s in seen).split(".") if b]
    assert np.mean(bursts) == pytest.approx(8.0, rel=0.15)
    always = SimulatedLps(LpsSpec())
    assert all(always.measure(k * 0.01, X_SR) is not None for k in range(1000))


def test_a_spec_from_a_file_takes_lists() -> None:
    spec = LpsSpec(bias_S=[0, 0, 1e-4], reflectors_R=[[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0]])  # type: ignore[arg-type]
    assert spec.bias_S == (0.0, 0.0, 1e-4) and spec.reflectors_R[1] == (0.0, 0.1, 0.0)
    assert hash(spec) == hash(LpsSpec(bias_S=spec.bias_S, reflectors_R=spec.reflectors_R))


def test_a_run_is_repeatable_for_a_seed() -> None:
    a, b = (SimulatedLps(LpsSpec(seed=5, dropout_fraction=0.2)) for _ in range(2))
    for k in range(200):
        sa, sb = a.measure(k * 0.01, X_SR), b.measure(k * 0.01, X_SR)
        assert (sa is None) == (sb is None)
        if sa is not None and sb is not None:
            np.testing.assert_array_equal(sa.X_SR, sb.X_SR)
    assert a.lost == b.lost > 0


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"reflectors_R": ((0, 0, 0), (0.1, 0, 0), (0.2, 0, 0))}, "collinear"),
        ({"reflectors_R": ((0, 0, 0), (0.1, 0, 0))}, "three points"),
        ({"dropout_fraction": 1.0}, "dropout_fraction"),
        ({"dropout_mean_samples": 0.5}, "dropout_mean_samples"),
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"noise_point_m": -1e-5}, "noise_point_m"),
        ({"bias_S": (0.0, 0.0)}, "bias_S"),
        ({"bias_S": "0 0 0"}, "bias_S"),
        ({"reflectors_R": ((0, 0, 0), (0.1, 0, 0), (0, "y", 0))}, "reflectors_R"),
    ],
)
def test_a_bad_spec_is_named(changes: dict[str, object], field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        LpsSpec(**changes)  # type: ignore[arg-type]


def _track(sensor: SimulatedLps | SimulatedTracker, motion: PaletteMotion) -> Array:
    """Position errors [m] of the estimator's prediction at each sample's arrival."""
    estimator = PaletteEstimator(EstimatorSpec(blend_s=0.0))
    errors = []
    for k in range(round(4.0 / sensor.period)):
        stamp = k * sensor.period
        sample = sensor.measure(stamp, motion.X_WP(stamp))
        if sample is None:  # line of sight lost: nothing to tell the estimator
            continue
        estimator.update(sample.stamp, sample.X_SR)
        if stamp > 0.5:
            t = sample.available + 0.001
            errors.append(np.linalg.norm(estimator.pose(t)[:3, 3] - motion.X_WP(t)[:3, 3]))
    return np.array(errors)


def test_the_estimator_tracks_a_moving_palette_through_the_lps_despite_occlusions() -> None:
    motion = PaletteMotion(kind="arc", speed=0.03, turn_rate=0.3)
    lps = _track(SimulatedLps(LpsSpec(dropout_fraction=0.05, seed=2)), motion)
    fastrak = _track(SimulatedTracker(), motion)
    assert np.sqrt(np.mean(lps**2)) < 0.05e-3
    assert np.sqrt(np.mean(lps**2)) < 0.2 * np.sqrt(np.mean(fastrak**2))  # no field distortion


def test_the_receiver_pose_follows_the_reflectors_not_their_layout() -> None:
    shifted = tuple((x + 0.05, y - 0.02, 0.01) for x, y, _ in LpsSpec().reflectors_R)
    sample = SimulatedLps(LpsSpec(noise=False, reflectors_R=shifted)).measure(
        0.0, transform(rot_z(1.0), [0.3, 0.0, 0.2])
    )
    assert sample is not None
    np.testing.assert_allclose(sample.X_SR, transform(rot_z(1.0), [0.3, 0.0, 0.2]), atol=1e-12)
