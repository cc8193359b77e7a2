"""The ball tracker (a cheap camera: rate, latency, noise, dropouts), the ballistic fit of its
samples with the encoders' estimate as the prior, and the catch it aims: the cradle really goes
there; without a sample the encoders' aim stands."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cellctl.bench import juggler_sensor_figure
from cellctl.control.juggler.ball_fit import BallFit
from cellctl.control.juggler.campaign import Campaign, CampaignConfig
from cellctl.control.juggler.thrower import ControllerSettings, ThrowController, run_throw
from cellctl.dynamics.juggler.ball import BallState
from cellctl.dynamics.juggler.encoder import Encoder
from cellctl.dynamics.juggler.parameters import RigParameters
from cellctl.dynamics.juggler.rig import JugglerRig, RigModels
from cellctl.errors import ConfigError
from cellctl.planning.juggler import forward_goal, plan_ruckig
from cellctl.sensors.ball_tracker import BallTracker, BallTrackerSpec

P = RigParameters()


def _frames(spec: BallTrackerSpec, seconds: float = 2.0) -> list[tuple[float, float, np.ndarray]]:
    tracker = BallTracker(spec, np.random.default_rng(1))
    out = []
    for k in range(int(seconds / 1e-3) + 1):
        t = k * 1e-3
        tracker.observe(t, np.array([0.1, 0.2, 0.3]))
        out += [(t, s.stamp, s.p) for s in tracker.ready(t)]
    return out


def test_the_tracker_keeps_its_rate_latency_noise_and_dropouts() -> None:
    spec = BallTrackerSpec(rate_hz=120.0, latency_s=0.015, noise_m=0.003, dropout=0.05)
    frames = _frames(spec)
    stamps = np.array([s for _, s, _ in frames])
    assert 0.9 * 240 <= len(frames) <= 240  # 2 s at 120 Hz, ~5 % lost
    assert all(t >= s + 0.015 - 1e-9 and t - s < 0.0161 for t, s, _ in frames)  # delivered late
    assert np.min(np.diff(stamps)) >= 1 / 120 - 1e-3  # frames on the 120 Hz clock (1 ms steps)
    noise = np.array([p for _, _, p in frames]) - [0.1, 0.2, 0.3]
    assert np.std(noise) == pytest.approx(0.003, rel=0.15)
    clean = _frames(BallTrackerSpec(noise_m=0.0, dropout=0.0))
    assert len(clean) == 239 and all(np.array_equal(p, [0.1, 0.2, 0.3]) for *_, p in clean)
    with pytest.raises(ConfigError, match="dropout"):
        BallTrackerSpec(dropout=1.0)


def test_the_fit_is_the_prior_without_samples_and_the_flight_with_them() -> None:
    truth = BallState(np.array([0.79, 0.2, 0.0]), np.array([-1.0, 0.0, 4.4]))
    prior = BallState(truth.p + 0.004, truth.v * 1.02)  # the encoders' estimate, 2 % off
    fit = BallFit(prior, 0.0, g=P.g, noise_sd=0.003, prior_position_sd=0.002, prior_speed_sd=0.03)
    assert np.allclose(fit.state(0.0).p, prior.p) and np.allclose(fit.state(0.0).v, prior.v)
    rng = np.random.default_rng(0)
    for t in np.arange(0.01, 0.3, 1 / 120):
        p = truth.p + truth.v * t + 0.5 * np.array([0.0, 0.0, -P.g]) * t * t
        fit.add(t, p + 0.003 * rng.standard_normal(3))
    now = fit.state(0.3)
    true_v = truth.v + np.array([0.0, 0.0, -P.g * 0.3])
    assert np.linalg.norm(now.v - true_v) < 0.02  # the prior was 0.09 m/s off
    assert fit.velocity_sd() < 0.015


def test_forward_throws_aimed_by_the_tracker_are_caught_and_more_tightly() -> None:
    on = Campaign(CampaignConfig(throws=6, throw="forward", seed=4)).run()
    off = Campaign(CampaignConfig(throws=6, throw="forward", seed=4, ball_sensor=False)).run()
    assert on["ball_sensor"] and not off["ball_sensor"]
    assert on["catch_rate"] == 1.0
    assert {o["aimed_by"] for o in on["outcomes"]} == {"tracker"}
    assert {o["aimed_by"] for o in off["outcomes"]} == {"encoders"}
    assert on["landing_error_m"]["mean"] < 0.5 * off["landing_error_m"]["mean"]


def test_without_a_sample_the_encoders_aim_stands_and_the_cradle_goes_there() -> None:
    rig = JugglerRig(P, 1e-3)
    ctl = ThrowController(P, ControllerSettings(ball_sensor=True), 1e-3, RigModels.nominal(P))
    rng = np.random.default_rng(0)
    plan = plan_ruckig(forward_goal(rig.arm, 1.0, P.g))
    every_frame_lost = BallTracker(BallTrackerSpec(dropout=0.999999), rng)
    result = run_throw(
        rig,
        ctl,
        plan,
        Encoder(P.encoder_quantum, 0.0, rng),
        Encoder(P.encoder_quantum, 0.0, rng),
        tracker=every_frame_lost,
    )
    assert result.aimed_by == "encoders" and result.reaims == 0
    assert result.caught, result.distance
    assert np.linalg.norm(result.landing - rig.cradle.p) <= P.cradle_radius + 0.01


def test_the_sensor_figure_is_drawn(tmp_path: Path) -> None:
    assert juggler_sensor_figure.main(["--out", str(tmp_path), "--throws", "1"]) == 0
    assert (tmp_path / "juggler-sensor.png").stat().st_size > 10_000
