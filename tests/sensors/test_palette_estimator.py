"""The palette estimator against ground truth: prediction through the latency, jitter
filtering, a smooth output with bounded jerk, the rotation chart, and its small parts."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cellctl.estimation._glide import (
    _jerk_ratio,
    bounded_glide,
    glide,
    glide_coefficients,
    peak_jerk,
)
from cellctl.estimation._kalman import PolynomialKalman, transition
from cellctl.estimation.palette import EstimatorSpec, PaletteEstimator
from cellctl.geometry import Array, rot_z, rotation_angle, so3_exp, transform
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
    for _ in range(40):
        e0, e1, e2 = rng.normal(size=3) * (1e-4, 1e-2, 1.0)
        error = (float(e0), float(e1), float(e2))
        omega = float(rng.uniform(10.0, 100.0))
        c = glide_coefficients(error, omega)
        np.testing.assert_allclose(glide(c, omega, 0.0), error, atol=1e-15)
        s = np.linspace(0.0, 20.0 / omega, 20001)
        p, dp, ddp = c[0] + s * c[1] + s * s * c[2], c[1] + 2 * s * c[2], 2 * c[2]
        g2 = np.exp(-omega * s) * (ddp - 2 * omega * dp + omega * omega * p)  # g'', vectorized
        numeric = float(np.abs(np.gradient(g2, s)).max())
        assert peak_jerk(c, omega) == pytest.approx(numeric, rel=2e-3)
        k = int(np.searchsorted(s, 0.3 / omega))
        assert glide(c, omega, float(s[k]))[2] == pytest.approx(g2[k], rel=1e-9, abs=1e-12)


def test_a_large_correction_glides_slower_within_the_bound() -> None:
    error = [(0.0, 0.0, 0.0)] * 6
    error[0] = (1e-3, 0.0, 0.0)  # [m] a 1 mm jump
    bound = [8.0] * 6
    c, omega = bounded_glide(error, 40.0, bound)
    assert omega < 40.0
    assert max(peak_jerk(ci, omega) for ci in c) <= 8.0 + 1e-9
    _, omega_small = bounded_glide([(1e-6, 0.0, 0.0), *error[1:]], 40.0, bound)
    assert omega_small == 40.0


def test_the_jerk_bound_decides_as_the_exact_peak_would() -> None:
    """The cheap bound |d0| + |d1|/(eω) + 4|d2|/(eω)² only skips the exact peak where that is
    within the limit: the ratio's verdict and, past the limit, its value are the exact ones."""
    rng = np.random.default_rng(5)
    limits = [8.0] * 3 + [80.0] * 3
    for _ in range(2000):
        omega = float(rng.uniform(4.0, 40.0))
        scale = 10.0 ** rng.uniform(-1.5, 0.5) / omega**3  # ratios around 1
        error = [
            tuple(float(v) for v in rng.normal(size=3) * (limit * scale, limit * scale * omega, 0))
            for limit in limits
        ]
        c = [glide_coefficients(e, omega) for e in error]  # type: ignore[arg-type]
        exact = max(peak_jerk(ci, omega) / limit for ci, limit in zip(c, limits, strict=True))
        ratio = _jerk_ratio(c, omega, limits)
        assert (ratio <= 1.0) == (exact <= 1.0)
        if exact > 1.0:
            assert ratio == exact


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_the_kalman_step_is_the_matrix_filter(order: int) -> None:
    """The written-out step (shared covariances, padded states) against the filter in matrices
    (F, Q from `transition`), on random intervals and measurements."""
    r = np.array([1e-8, 1e-8, 1e-8, 1e-6, 1e-6, 4e-6])  # three groups of noise
    q = np.array([0.1, 0.1, 0.1, 1.0, 1.0, 0.3]) ** 2
    kf = PolynomialKalman(order, r, np.sqrt(q))
    rng = np.random.default_rng(order)
    z = rng.normal(size=6)
    kf.reset(z, (1.0, 10.0, 100.0))
    x = np.zeros((6, order))
    x[:, 0] = z
    P = np.array([np.diag((ri, 1.0, 10.0, 100.0)[:order]) for ri in r])
    for _ in range(300):
        dt = float(rng.uniform(0.007, 0.01))
        z = z + rng.normal(scale=1e-3, size=6)
        kf.step(dt, z)
        F, Q = transition(order, dt)
        x, P = x @ F.T, F @ P @ F.T + q[:, None, None] * Q
        K = P[:, :, 0] / (P[:, 0, 0] + r)[:, None]
        x, P = x + K * (z - x[:, 0])[:, None], P - K[:, :, None] * P[:, None, 0, :]
    # An estimated k-th derivative carries the measurements' rounding times ~1/dtᵏ.
    np.testing.assert_allclose(kf.x, x, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(kf.P, P, rtol=1e-10, atol=1e-20)
    with pytest.raises(ValueError, match="read-only"):
        kf.x[0, 0] = 1.0


# -- the frozen reference --------------------------------------------------------------------
# tests/sensors/data/palette_reference.npz: recorded-like tracker sequences (stamps jittered by
# ±40 µs, handed over 4–6 ms late, dropouts, jumps, repeated samples) and the poses that the
# estimator of commit f476384 (numpy throughout, before the float rewrite) gave for them, the
# servo asking every tick (1 ms) one tick ahead and, after a sample, once more for half a tick
# ago (before the latest join: the previous piece).
# `python tests/sensors/test_palette_estimator.py` records it anew from the current
# implementation: only for an intended change of the outputs.
REFERENCE = Path(__file__).parent / "data" / "palette_reference.npz"
SCENARIOS: dict[str, tuple[float, dict[str, float]]] = {  # name → [s], EstimatorSpec changes
    "arc_jump_dropout": (1.2, {}),  # a 2 mm jump (the glide slowed), 0.1 s without samples
    "turning": (1.0, {}),  # at 2 rad/s: the chart moves on every 0.25 s
    "order3_held": (1.0, {"order": 3, "max_prediction_s": 0.05}),  # a 0.15 s dropout: held
    "order2_no_glide": (0.5, {"order": 2, "blend_s": 0.0}),
    "tight_jerk": (0.8, {"max_glide_jerk_m_s3": 0.5, "max_glide_jerk_rad_s3": 5.0}),  # a jump
}
KEEP_EVERY = 20  # of the servo's poses, the ones kept (all are asked for)


def _sequence(name: str, seed: int) -> tuple[Array, Array]:
    """Stamps (N,) [s] and X_SR[:3] (N, 3, 4) [m] of a tracker at 120 Hz."""
    rng = np.random.RandomState(seed)
    seconds, spin, jump, gap = SCENARIOS[name][0], 0.4, math.inf, (math.inf, math.inf)
    if name == "arc_jump_dropout":
        jump, gap = 0.6, (0.85, 0.95)
    elif name == "turning":
        spin = 2.0
    elif name == "order3_held":
        gap = (0.6, 0.75)
    elif name == "tight_jerk":
        spin, jump = 1.5, 0.5
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    stamps, X = [], []
    for k in range(round(seconds * 120)):
        t = k / 120 + rng.uniform(-40e-6, 40e-6)
        w = axis * (spin * t + 0.1 * math.sin(t)) + rng.normal(scale=2.5e-4, size=3)
        p = np.array([0.4 + 0.05 * math.cos(0.7 * t), 0.05 * math.sin(0.7 * t), 0.01 * t])
        p = p + rng.normal(scale=0.9e-4, size=3) + (t > jump) * np.array([2e-3, -1e-3, 5e-4])
        if not gap[0] < t < gap[1]:
            stamps.append(t)
            X.append(transform(so3_exp(w), p)[:3])
    return np.array(stamps), np.array(X)


def _drive(estimator: Any, stamps: Array, X_SR: Array) -> Array:
    """The poses (M, 3, 4) the servo gets, asked for as `_servo` does (each sample handed over
    4–6 ms after its stamp, some ticks get two; every 7th repeated and changed), and for half a
    tick ago after every fourth sample."""
    out, k = [], 0
    available = stamps + 0.004 + 0.0005 * (np.arange(len(stamps)) * 3 % 5)  # [s]
    for tick in range(round((available[-1] + 0.05) * 1000)):
        now = (tick + 1) * TICK
        arrived = False
        while k < len(stamps) and available[k] <= now:
            X = np.vstack([X_SR[k], (0.0, 0.0, 0.0, 1.0)])
            estimator.update(float(stamps[k]), X)
            if k % 7 == 3:
                estimator.update(float(stamps[k]), X + 0.01)  # repeated: nothing new
            arrived, k = arrived or k % 4 == 0, k + 1
        if estimator.last_stamp is not None:
            X_hat = estimator.pose(now + TICK)
            if tick % KEEP_EVERY == 0:
                out.append(X_hat[:3])
            if arrived:
                out.append(estimator.pose(now - 0.5 * TICK)[:3])  # before the latest join
    return np.array(out)


def _record(make: Callable[..., Any]) -> dict[str, Array]:
    """The reference data, from the estimator that make(**changes) builds."""
    data = {}
    for seed, (name, (_, changes)) in enumerate(SCENARIOS.items()):
        stamps, X_SR = data[f"{name}.stamps"], data[f"{name}.X_SR"] = _sequence(name, seed)
        data[f"{name}.poses"] = _drive(make(**changes), stamps, X_SR)
    return data


def test_the_estimator_gives_the_frozen_reference_poses() -> None:
    """The float implementation against the numpy one it replaced, on the recorded sequences:
    positions to 1e-12 m. Rotations to 1e-11: where the chart moves on, its central differences
    divide by (1 ms)², so the reference itself moves by up to 4e-12 for a one-ulp change of
    its inputs (measured); elsewhere they agree to ~1e-15 as well."""
    data = np.load(REFERENCE)
    for name, (_, changes) in SCENARIOS.items():
        estimator = PaletteEstimator(EstimatorSpec(**changes))  # type: ignore[arg-type]
        poses = _drive(estimator, data[f"{name}.stamps"], data[f"{name}.X_SR"])
        expected = data[f"{name}.poses"]
        assert poses.shape == expected.shape, name
        np.testing.assert_allclose(poses[:, :, 3], expected[:, :, 3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(poses[:, :, :3], expected[:, :, :3], rtol=0, atol=1e-11)


if __name__ == "__main__":
    REFERENCE.parent.mkdir(exist_ok=True)
    data = _record(lambda **changes: PaletteEstimator(EstimatorSpec(**changes)))
    np.savez_compressed(REFERENCE, **data)  # type: ignore[arg-type]
