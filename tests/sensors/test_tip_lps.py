"""The tool-tip LPS and the hybrid sensor vector built from it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellctl.errors import ConfigError
from cellctl.geometry import inverse, rot_z, transform
from cellctl.sensors.force import ForceSample
from cellctl.sensors.hybrid import SensorPairingError, hybrid_sample
from cellctl.sensors.tip_lps import SimulatedTipLps, TipLpsSpec
from cellctl.sensors.tracker import TrackerSample


def test_samples_carry_latency_and_the_specified_noise() -> None:
    lps = SimulatedTipLps(TipLpsSpec(rate_hz=250.0, latency_s=0.004, noise_m=0.05e-3, seed=7))
    assert lps.period == pytest.approx(0.004)
    p = np.array([0.4, -0.1, 0.2])
    samples = [lps.measure(0.004 * k, p) for k in range(4000)]
    assert samples[10].available == pytest.approx(samples[10].stamp + 0.004)
    errors = np.array([s.p_S - p for s in samples])
    rms_3d = math.sqrt(np.mean(np.sum(errors**2, axis=1)))
    assert rms_3d == pytest.approx(0.05e-3, rel=0.05)
    assert np.abs(errors.mean(axis=0)).max() < 3e-6  # white, unbiased


def test_noise_off_and_scale_error() -> None:
    lps = SimulatedTipLps(TipLpsSpec(noise=False, scale_error=1e-4))
    np.testing.assert_allclose(lps.measure(0.0, [1.0, 2.0, 3.0]).p_S, [1.0001, 2.0002, 3.0003])


def test_same_seed_same_samples() -> None:
    a, b = SimulatedTipLps(TipLpsSpec(seed=5)), SimulatedTipLps(TipLpsSpec(seed=5))
    np.testing.assert_array_equal(a.measure(0.0, np.zeros(3)).p_S, b.measure(0.0, np.zeros(3)).p_S)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("rate_hz", 0.0, "rate_hz"),
        ("latency_s", -1.0, "latency_s"),
        ("noise_m", math.nan, "noise_m"),
    ],
)
def test_bad_spec_is_named(field: str, value: float, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        TipLpsSpec(**{field: value})  # type: ignore[arg-type]


def test_hybrid_sample_puts_the_tip_in_the_palette_frame() -> None:
    X_SR = transform(rot_z(0.3), [0.1, 0.2, 0.3])
    X_RP = transform(np.eye(3), [-0.03, -0.02, -0.005])
    p_P_true = np.array([0.01, -0.02, -0.001])
    X_SP = X_SR @ X_RP
    p_S = X_SP[:3, :3] @ p_P_true + X_SP[:3, 3]
    from cellctl.sensors.tip_lps import TipSample

    tip = TipSample(1.0, 1.003, p_S)
    palette = TrackerSample(1.0, 1.003, X_SR)
    force = ForceSample(0.999, 1.0, 0.8)
    s = hybrid_sample(tip, palette, X_RP, force)
    np.testing.assert_allclose(s.p_P, p_P_true, atol=1e-15)
    np.testing.assert_allclose(s.X_SP, X_SP)
    assert s.normal_force == 0.8 and s.available == pytest.approx(1.003)
    np.testing.assert_allclose(inverse(s.X_SP) @ np.r_[p_S, 1.0], np.r_[p_P_true, 1.0], atol=1e-15)


def test_hybrid_sample_refuses_mismatched_stamps() -> None:
    from cellctl.sensors.tip_lps import TipSample

    tip = TipSample(1.0, 1.003, np.zeros(3))
    with pytest.raises(SensorPairingError, match="differ"):
        hybrid_sample(tip, TrackerSample(1.005, 1.008, np.eye(4)), np.eye(4), ForceSample(1, 1, 0))
    with pytest.raises(SensorPairingError, match="after the LPS stamp"):
        hybrid_sample(tip, TrackerSample(1.0, 1.003, np.eye(4)), np.eye(4), ForceSample(1.01, 1, 0))
