"""The optional disturbance model: its processes' statistics, its effect on the plant's
stiction, off by default, reproducible by seed, and what it does to the campaign's readings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellctl.control.pendulum_campaign import CampaignSpec, run_campaign
from cellctl.control.pendulum_common import wrap_angle
from cellctl.control.pendulum_rig import SimulatedRig
from cellctl.control.pendulum_supervisor import Mode
from cellctl.dynamics.cart_pole import CartPoleParams, CartPolePlant, CartPoleState
from cellctl.dynamics.cart_pole_disturbance import CartPoleDisturbance, DisturbanceProcess
from cellctl.errors import ConfigError

P = CartPoleParams()
MEDIUM = CartPoleDisturbance(cart_force_rms=1.0, pendulum_torque_rms=1e-3)
HIGH = CartPoleDisturbance(cart_force_rms=2.0, pendulum_torque_rms=2e-3)


def test_each_process_has_its_rms_and_its_first_order_bandwidth() -> None:
    spec = CartPoleDisturbance(
        cart_force_rms=1.5, cart_force_bandwidth=5.0, pendulum_torque_rms=2e-3,
        pendulum_torque_bandwidth=2.0, seed=7,
    )  # fmt: skip
    dt = 1e-3
    process = DisturbanceProcess(spec, dt)
    d = np.array([process.step() for _ in range(200_000)])  # 200 s
    for column, rms, bandwidth in ((0, 1.5, 5.0), (1, 2e-3, 2.0)):
        v = d[:, column]
        assert np.sqrt(np.mean(v**2)) == pytest.approx(rms, rel=0.05)
        lag = round(1.0 / (2.0 * math.pi * bandwidth) / dt)  # one time constant: e^-1
        r = np.mean(v[:-lag] * v[lag:]) / np.mean(v**2)
        assert r == pytest.approx(math.exp(-1.0), abs=0.05)
    again = DisturbanceProcess(spec, dt)
    other = DisturbanceProcess(spec, dt, stream=1)
    assert [again.step() for _ in range(3)] == [tuple(x) for x in d[:3]]
    assert other.step() != tuple(d[0])


def test_a_pendulum_torque_beyond_the_bearings_coulomb_breaks_its_stiction_at_upright() -> None:
    for torque, moves in ((2e-3, False), (4e-3, True)):  # the Coulomb is 3e-3 N·m
        plant = CartPolePlant(P)
        plant.reset(CartPoleState(0.0, 0.0, 0.0, 0.0))
        for _ in range(20):
            plant.step(0.0, pendulum_torque=torque)
        assert (plant.state.theta != 0.0) is moves, torque
    plant = CartPolePlant(P)
    plant.reset(CartPoleState(0.0, math.pi, 0.0, 0.0))
    for _ in range(20):
        plant.step(0.0, cart_force=1.0)  # below the cart's 1.9 N breakaway at mid-rail
    assert plant.state.x == 0.0
    plant.step(0.0, cart_force=3.0)
    assert plant.state.x_dot > 0.0


def test_off_by_default_and_a_zero_disturbance_is_no_disturbance() -> None:
    assert not CartPoleDisturbance().active
    assert SimulatedRig(P).disturbance is None
    runs = []
    for disturbance in (None, CartPoleDisturbance(seed=3)):
        rig = SimulatedRig(P, disturbance=disturbance)
        rig.start_hanging_at_left()
        rig.enable(True)
        runs.append([rig.loop_step().truth for _ in range(400)])
    assert runs[0] == runs[1]


def upright_hold(disturbance: CartPoleDisturbance, seconds: float = 10.0) -> list[float]:
    """The LQG holding from upright rest at mid-rail (the catch taken out of the picture: a
    hard catch can be lost, which the campaign's sensitivity table reports); the readings."""
    rig = SimulatedRig(P, stabiliser="lqg", disturbance=disturbance)
    rig.start_hanging_at_left()  # the encoders zeroed where the thesis zeroes them
    rig.plant.reset(CartPoleState(0.0, 0.0, 0.0, 0.0))
    rig.loop.reset(*rig.encoders.read(rig.plant.state))
    rig.enable(True)
    readings = []
    for _ in range(round(seconds / 0.005)):
        s = rig.loop_step()
        assert s.out.mode is not Mode.SWING_UP and not s.contact  # caught at once, held
        readings.append(wrap_angle(s.theta_meas))
    return readings


def test_disturbed_the_held_pendulum_moves_through_several_counts_reproducibly() -> None:
    count = 2.0 * math.pi / 2000
    assert len({round(r / count) for r in upright_hold(CartPoleDisturbance())}) == 1  # stuck
    readings = upright_hold(HIGH)
    assert len({round(r / count) for r in readings}) >= 5  # no longer stuck on one count
    assert upright_hold(HIGH) == readings
    other = CartPoleDisturbance(cart_force_rms=2.0, pendulum_torque_rms=2e-3, seed=1)
    assert upright_hold(other) != readings


def test_a_disturbed_campaign_says_so_in_its_summary() -> None:
    spec = CampaignSpec(swing_ups=("sign_based",), stabilisers=(), tip_mass_changes=(0.0,))
    summary = run_campaign(spec, disturbance=MEDIUM)
    assert summary["disturbance"]["cart_force_rms"] == 1.0
    assert "disturbance" not in run_campaign(spec)


def test_bad_disturbance_settings_are_refused_naming_the_key() -> None:
    with pytest.raises(ConfigError, match="cart_force_rms must be a finite number ≥ 0"):
        CartPoleDisturbance(cart_force_rms=-1.0)
    with pytest.raises(ConfigError, match="pendulum_torque_bandwidth must be > 0"):
        CartPoleDisturbance(pendulum_torque_bandwidth=0.0)
    with pytest.raises(ConfigError, match="seed must be a whole number"):
        CartPoleDisturbance(seed=True)
    with pytest.raises(ConfigError, match=r"rig\.disturbance: unknown key\(s\) force; allowed: "):
        CartPoleDisturbance.from_mapping({"force": 1.0}, "rig.disturbance")
    assert CartPoleDisturbance.from_mapping({"cart_force_rms": 2}, "d").cart_force_rms == 2
