"""The cart-pole model: its physics, frictions, stops, amplifier and encoders."""

from __future__ import annotations

import math

import pytest

from cellctl.dynamics.cart_pole import (
    CartPoleParams,
    CartPolePlant,
    CartPoleState,
    cart_friction_position_fit,
)
from cellctl.dynamics.cart_pole_encoders import Encoders, EncoderSpec
from cellctl.errors import ConfigError

FRICTIONLESS = CartPoleParams(cart_friction=(), pendulum_friction=())


def total_energy(p: CartPoleParams, s: CartPoleState) -> float:
    m, arm = p.tip_mass, p.tip_distance
    kinetic = (
        0.5 * (p.cart_mass + m) * s.x_dot**2 + m * arm * math.cos(s.theta) * s.x_dot * s.theta_dot
    )
    return kinetic + p.pendulum_energy(s.theta, s.theta_dot)


def test_thesis_numbers_are_where_the_docstring_says() -> None:
    p = CartPoleParams()
    assert p.force_per_amp == pytest.approx(3.1133, abs=1e-4)  # eq. A.1
    assert p.tip_mass * p.gravity * p.tip_distance == pytest.approx(0.8236)  # eq. F.16
    assert p.force(100.0) == pytest.approx(11.0 * p.force_per_amp)
    assert p.force(-100.0) == pytest.approx(-12.0 * p.force_per_amp)


def test_without_friction_a_free_swing_keeps_its_energy() -> None:
    plant = CartPolePlant(FRICTIONLESS, dt=1e-4)
    plant.reset(CartPoleState(0.0, 2.0, 0.0, 0.0))
    e0 = total_energy(FRICTIONLESS, plant.state)
    for _ in range(20_000):  # 2 s
        plant.step(0.0)
    assert total_energy(FRICTIONLESS, plant.state) == pytest.approx(e0, abs=2e-3 * abs(e0))
    assert not plant.contact


def test_pendulum_friction_and_drag_take_the_energy_of_a_swing() -> None:
    p = CartPoleParams()
    plant = CartPolePlant(p)
    plant.reset(CartPoleState(0.0, 2.0, 0.0, 0.0))
    e0 = p.pendulum_energy(2.0, 0.0)
    plant.advance(0.0, 5.0)
    assert p.pendulum_energy(plant.state.theta, plant.state.theta_dot) < e0 - 0.05


def test_the_cart_sticks_below_its_position_dependent_breakaway_and_slips_above() -> None:
    p = CartPoleParams()
    fit = cart_friction_position_fit()
    q_centre = p.half_rail  # the fit's coordinate at x = 0
    right = float(fit.breakaway(q_centre, 1.0))
    left = float(fit.breakaway(q_centre, -1.0))
    assert right == pytest.approx(3.3015 - 3.5249 * 0.4)
    assert left == pytest.approx(3.6588 - 2.8709 * 0.4)
    for direction, level in ((1.0, right), (-1.0, left)):
        for share, moves in ((0.9, False), (1.1, True)):
            plant = CartPolePlant(p)
            plant.reset(CartPoleState(0.0, math.pi, 0.0, 0.0))
            plant.advance(direction * share * level / p.force_per_amp, 0.2)
            assert (abs(plant.state.x) > 1e-4) is moves, (direction, share)


def test_the_hanging_pendulum_sticks_within_its_coulomb_level() -> None:
    p = CartPoleParams()
    mgl = p.tip_mass * p.gravity * p.tip_distance
    held = math.pi + 0.9 * math.asin(0.0030 / mgl)  # gravity just below the breakaway
    plant = CartPolePlant(p)
    plant.reset(CartPoleState(0.0, held, 0.0, 0.0))
    plant.advance(0.0, 0.5)
    assert plant.state.theta == held
    plant.reset(CartPoleState(0.0, math.pi + 0.05, 0.0, 0.0))
    plant.advance(0.0, 0.1)
    assert plant.state.theta != math.pi + 0.05


def test_an_end_stop_stops_the_cart_and_keeps_the_pendulums_momentum() -> None:
    p = FRICTIONLESS
    plant = CartPolePlant(p)
    x0 = p.half_rail - 0.0005
    plant.reset(CartPoleState(x0, 0.5, 1.0, 0.0))
    m, arm, J = p.tip_mass, p.tip_distance, p.pendulum_inertia
    for _ in range(10):
        before = plant.state
        plant.step(0.0)
        if plant.contact:
            break
    assert plant.contact and plant.contacts == 1
    after = plant.state
    assert after.x == p.half_rail and after.x_dot == 0.0
    momentum_before = m * arm * math.cos(before.theta) * before.x_dot + J * before.theta_dot
    assert J * after.theta_dot == pytest.approx(momentum_before, rel=0.02)


def test_tip_mass_change_and_bad_parameters() -> None:
    p = CartPoleParams().with_tip_mass_change(-0.050)
    assert p.tip_mass == pytest.approx(0.201)
    with pytest.raises(ConfigError, match="tip mass"):
        CartPoleParams().with_tip_mass_change(-0.3)
    with pytest.raises(ConfigError, match="rail_length"):
        CartPoleParams(rail_length=0.0)
    with pytest.raises(ConfigError, match="current_min"):
        CartPoleParams(current_min=1.0)


def test_encoders_quantize_from_the_reset_and_carry_a_reset_error() -> None:
    p = CartPoleParams()
    spec = EncoderSpec()
    assert spec.cart_resolution == pytest.approx(2 * math.pi * 0.03 / 2000)
    enc = Encoders(spec, p)
    enc.reset(CartPoleState(-p.half_rail, math.pi, 0.0, 0.0))
    x, theta = enc.read(CartPoleState(0.1234567, 3.0, 0.0, 0.0))
    assert abs(x - 0.1234567) <= spec.cart_resolution / 2
    assert abs(theta - 3.0) <= spec.angle_resolution / 2
    assert (x + p.half_rail) / spec.cart_resolution == pytest.approx(
        round((x + p.half_rail) / spec.cart_resolution), abs=1e-9
    )
    # reset with the pendulum 0.02 rad off hanging (appendix H): every reading is off by that
    enc.reset(CartPoleState(-p.half_rail, math.pi + 0.02, 0.0, 0.0))
    _, theta = enc.read(CartPoleState(0.0, 0.3, 0.0, 0.0))
    assert theta == pytest.approx(0.3 - 0.02, abs=spec.angle_resolution)
    with pytest.raises(ConfigError, match="cart_counts_per_rev"):
        EncoderSpec(cart_counts_per_rev=0)
