"""The palette estimator against ground truth: prediction through the latency, jitter
filtering, a smooth output with bounded jerk, the rotation chart, and its small parts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellctl.estimation._glide import bounded_glide, glide, glide_coefficients, peak_jerk
from cellctl.estimation._kalman import PolynomialKalman, transition
from cellctl.estimation.palette import EstimatorSpec, PaletteEstimator
from cellctl.geometry import Array, rot_z, rotation_angle, transform
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.sensors.tracker import SimulatedTracker, TrackerSpec

IDEAL = TrackerSpec(distortion=False, jitter=False)
JITTER = TrackerSpec(distortion=False)
TICK = 1e-3  # [s] the servo's


def _servo(
    tracker_spec: TrackerSpec,
    X_SR_at: object,
    *,
    seconds: float = 3.0,
    estimator: PaletteEstimator | None = None,
) -> tuple[Array, Array, Array]:
    """As the robot device runs it: each sample handed over when it arrives (stamp + latency),
    the pose asked for one tick ahead every tick. Returns t (N,), X̂ (N, 4, 4), X (N, 4, 4)."""
    truth = X_SR_at  # t -> (4, 4)
    assert callable(truth)
    tracker, est = SimulatedTracker(tracker_spec), estimator or PaletteEstimator()
    pending, k = [], 0
    ts, est_X, true_X = [], [], []
    for i in range(round(seconds / TICK)):
        now = (i + 1) * TICK
        while k * tracker.period <= now:
            pending.append(tracker.measure(k * tracker.period, truth(k * tracker.period)))
            k += 1
        while pending and pending[0].available <= now:
            sample = pending.pop(0)
            est.update(sample.stamp, sample.X_SR)
        if est.last_stamp is not None:
            ts.append(now + TICK)
            est_X.append(est.pose(now + TICK))
            true_X.append(truth(now + TICK))
    return np.array(ts), np.array(est_X), np.array(true_X)


def _errors(t: Array, X: Array, truth: Array, after: float = 1.0) -> tuple[Array, Array]:
    """Position [m] and angle [rad] errors after the filter has settled."""
    keep = t > after
    dp = np.linalg.norm(X[keep, :3, 3] - truth[keep, :3, 3], axis=1)
    da = rotation_angle(np.swapaxes(truth[keep, :3, :3], 1, 2) @ X[keep, :3, :3])
    return dp, da


def _rms(v: Array) -> float:
    return float(np.sqrt(np.mean(np.square(v))))


ARC = PaletteMotion(kind="arc", speed=0.05, turn_rate=0.5)


def test_a_smooth_motion_is_predicted_through_the_latency_without_lag() -> None:
    """5–13 ms ahead of the latest sample on a palette at 50 mm/s turning at 0.5 rad/s: an
    unpredicted pose would be 0.25–0.65 mm behind."""
    t, X, truth = _servo(IDEAL, ARC.X_WP)
    dp, da = _errors(t, X, truth)
    assert _rms(dp) < 0.04e-3
    assert _rms(da) < math.radians(0.025)


def test_the_filter_alone_tracks_a_constant_jerk_motion_exactly() -> None:
    """The constant-jerk model: a cubic path is inside it, so nothing is left once settled."""

    def X(t: float) -> Array:
        return transform(rot_z(0.2 * t + 0.05 * t**3), [0.3 + 0.02 * t**3, 0.01 * t**2, 0.0])

    t, Xh, truth = _servo(IDEAL, X, estimator=PaletteEstimator(EstimatorSpec(blend_s=0.0)))
    dp, da = _errors(t, Xh, truth, after=2.5)
    assert dp.max() < 1e-7
    assert da.max() < 1e-6


def test_jitter_is_filtered_to_well_below_the_raw_jitter() -> None:
    """The position to 0.64× the raw jitter (0.096 of 0.15 mm, measured). The angle stays near
    the raw jitter's level (1.16×: lag and noise traded at the task point, where the angle
    counts ×0.08 m — an order less than the position)."""
    t, X, truth = _servo(JITTER, ARC.X_WP, seconds=4.0)
    dp, da = _errors(t, X, truth)
    assert _rms(dp) < 0.7 * JITTER.jitter_position_m
    assert _rms(da) < 1.3 * JITTER.jitter_angle_rad


def test_the_output_is_twice_differentiable_with_its_jerk_bounded() -> None:
    """What keeps the setpoint stream from treating the target as stepping: the acceleration
    changes by no more than the jerk bound allows from tick to tick, new samples or not."""
    spec = EstimatorSpec()
    t, X, _ = _servo(JITTER, ARC.X_WP, seconds=3.0)
    keep = t > 0.5
    p = X[keep, :3, 3]
    jerk = np.abs(np.diff(p, 3, axis=0)) / TICK**3  # [m/s³] per axis
    # The glide's own bound, plus the prediction's estimated jerk (the palette's is ~0.1).
    assert jerk.max() < spec.max_glide_jerk_m_s3 + 2.0
    accel_step = np.abs(np.diff(p, 2, axis=0)[1:] - np.diff(p, 2, axis=0)[:-1]) / TICK**2
    assert accel_step.max() < (spec.max_glide_jerk_m_s3 + 2.0) * TICK + 1e-9


def test_without_the_glide_each_sample_makes_a_step() -> None:
    """The contrast: jumping onto each new prediction makes acceleration spikes."""
    est = PaletteEstimator(EstimatorSpec(blend_s=0.0))
    t, X, _ = _servo(JITTER, ARC.X_WP, seconds=2.0, estimator=est)
    p = X[t > 0.5, :3, 3]
    assert (np.abs(np.diff(p, 3, axis=0)) / TICK**3).max() > 1e3


def test_the_rotation_chart_moves_on_without_a_seam() -> None:
    """Turning on and on (several re-centrings of the chart at 0.5 rad) at 1 rad/s."""

    def X(t: float) -> Array:
        return transform(
            rot_z(1.0 * t) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0.0]]), [0.4, 0, 0]
        )

    t, Xh, truth = _servo(IDEAL, X, seconds=3.0)
    _, da = _errors(t, Xh, truth, after=0.5)
    assert da.max() < math.radians(0.01)
    steps = rotation_angle(np.swapaxes(Xh[:-1, :3, :3], 1, 2) @ Xh[1:, :3, :3])
    assert np.all(np.abs(steps[t[1:] > 0.5] - 1.0 * TICK) < 1e-5)  # 1 mrad a tick, no jump


def test_the_pose_is_held_past_the_prediction_horizon() -> None:
    est = PaletteEstimator(EstimatorSpec(max_prediction_s=0.1))
    for k in range(60):
        est.update(k / 120, transform(np.eye(3), [0.4 + 0.05 * k / 120, 0.0, 0.0]))
    last = 59 / 120
    np.testing.assert_allclose(est.pose(last + 0.1), est.pose(last + 5.0), atol=1e-12)
    assert est.pose(last + 0.1)[0, 3] == pytest.approx(0.4 + 0.05 * (last + 0.1), abs=1e-5)


def test_an_old_or_repeated_sample_changes_nothing() -> None:
    est = PaletteEstimator()
    for k in range(40):
        est.update(k / 120, transform(np.eye(3), [0.4, 0.01 * k / 120, 0.0]))
    before = est.pose(0.4)
    est.update(39 / 120, transform(np.eye(3), [1.0, 1.0, 1.0]))
    est.update(10 / 120, transform(np.eye(3), [1.0, 1.0, 1.0]))
    np.testing.assert_array_equal(est.pose(0.4), before)
    assert est.last_stamp == pytest.approx(39 / 120)


def test_the_estimator_needs_a_sample_first() -> None:
    with pytest.raises(RuntimeError, match="no tracker sample"):
        PaletteEstimator().pose(0.0)


def test_a_sample_that_is_not_finite_is_refused() -> None:
    est = PaletteEstimator()
    est.update(0.0, np.eye(4))
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        est.update(0.01, bad)
    with pytest.raises(ValueError, match="not finite"):
        est.update(math.inf, np.eye(4))
    assert est.last_stamp == 0.0


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"order": 5}, "order"),
        ({"position_noise_m": 0.0}, "position_noise_m"),
        ({"angle_process_density": -1.0}, "angle_process_density"),
        ({"max_glide_jerk_m_s3": 0.0}, "max_glide_jerk_m_s3"),
        ({"blend_s": -0.01}, "blend_s"),
    ],
)
def test_a_bad_spec_is_named(changes: dict[str, float], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        EstimatorSpec(**changes)  # type: ignore[arg-type]


def test_the_transition_integrates_the_process_noise_exactly() -> None:
    """Q against a Monte Carlo of white noise on the highest derivative, integrated finely."""
    order, dt, steps, runs = 3, 0.01, 200, 4000
    rng = np.random.default_rng(0)
    h = dt / steps
    F_h, _ = transition(order, h)
    x = np.zeros((runs, order))
    for _ in range(steps):
        x = x @ F_h.T
        x[:, -1] += rng.normal(scale=math.sqrt(h), size=runs)  # unit-density white noise
    _, Q = transition(order, dt)
    np.testing.assert_allclose(np.cov(x.T), Q, rtol=0.12, atol=1e-12)


def test_the_kalman_filter_converges_to_a_constant_velocity() -> None:
    kf = PolynomialKalman(2, np.array([1e-6]), np.array([1e-3]))
    kf.reset(np.array([0.0]), (1.0,))
    for k in range(1, 200):
        kf.step(0.01, np.array([0.5 * 0.01 * k]))
    assert kf.x[0, 1] == pytest.approx(0.5, rel=1e-3)


def test_the_glide_starts_on_the_old_state_and_its_peak_jerk_is_exact() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        error = rng.normal(size=(3, 2)) * np.array([[1e-4], [1e-2], [1.0]])
        omega = float(rng.uniform(10.0, 100.0))
        c = glide_coefficients(error, omega)
        np.testing.assert_allclose(glide(c, omega, 0.0), error, atol=1e-15)
        s = np.linspace(0.0, 20.0 / omega, 20001)[:, None]
        p, dp, ddp = c[0] + s * c[1] + s * s * c[2], c[1] + 2 * s * c[2], 2 * c[2]
        g2 = np.exp(-omega * s) * (ddp - 2 * omega * dp + omega * omega * p)  # g'', vectorized
        numeric = np.abs(np.gradient(g2, s[:, 0], axis=0)).max(axis=0)
        np.testing.assert_allclose(peak_jerk(c, omega), numeric, rtol=2e-3)
        np.testing.assert_allclose(
            glide(c, omega, 0.3 / omega)[2], g2[np.searchsorted(s[:, 0], 0.3 / omega)], rtol=1e-3
        )


def test_a_large_correction_glides_slower_within_the_bound() -> None:
    error = np.zeros((3, 6))
    error[0, 0] = 1e-3  # [m] a 1 mm jump
    bound = np.full(6, 8.0)
    c, omega = bounded_glide(error, 40.0, bound)
    assert omega < 40.0
    assert peak_jerk(c, omega).max() <= 8.0 + 1e-9
    _, omega_small = bounded_glide(error * 1e-3, 40.0, bound)
    assert omega_small == 40.0
