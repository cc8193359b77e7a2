"""The juggler rig's model: the report's constants, the cradle geometry and its inverse, the
pouch's contact condition, and catch detection on a ball dropped into (or beside) the hoop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellctl.dynamics.juggler.ball import BallState
from cellctl.dynamics.juggler.cradle import contact_force
from cellctl.dynamics.juggler.geometry import ArmGeometry
from cellctl.dynamics.juggler.parameters import (
    RigParameters,
    pan_model,
    power_law_matching_line,
    scale_model,
    tilt_model,
)
from cellctl.dynamics.juggler.rig import JugglerRig
from cellctl.effects import TorqueSaturation, ViscousPower
from cellctl.errors import ConfigError

P = RigParameters()
ARM = ArmGeometry(P.throw_radius, P.pan_offset)


def test_the_report_constants_come_out_of_their_factors() -> None:
    assert P.tilt_gain == pytest.approx(0.12753, abs=1e-5)  # not the printed 0.12573
    line = pan_model(P).saturations[0]
    assert line.v_max == pytest.approx(6.0, rel=0.01)  # Table 1: pan's maximum speed
    assert isinstance(tilt_model(P, with_ball=True).effects[1], ViscousPower)


def test_the_power_law_reproduces_the_line_fit_it_was_chosen_by() -> None:
    b = power_law_matching_line(0.0436, 0.1, 12.0, 1.7)
    v = np.linspace(0.1, 12.0, 300)
    slope = np.polyfit(v, b * v**1.7, 1)[0]
    assert slope == pytest.approx(0.0436, rel=1e-3)


def test_the_thrown_arm_loses_the_ball_inertia_and_weight() -> None:
    held, thrown = tilt_model(P, with_ball=True), tilt_model(P, with_ball=False)
    assert held.inertia - thrown.inertia == pytest.approx(P.ball_mass * P.throw_radius**2)
    assert float(held.conservative_torque(math.pi / 2)) - float(
        thrown.conservative_torque(math.pi / 2)
    ) == pytest.approx(P.ball_mgl)


def test_scaling_changes_friction_and_inertia_only() -> None:
    m = pan_model(P)
    s = scale_model(m, friction=1.1, inertia=0.95)
    assert s.inertia == pytest.approx(0.95 * m.inertia)
    assert float(s.friction_torque(0.0, 2.0)) == pytest.approx(
        1.1 * float(m.friction_torque(0.0, 2.0))
    )
    assert s.saturations == m.saturations
    with pytest.raises(ConfigError):
        scale_model(m, friction=0.0)


def test_every_cradle_position_is_on_the_sphere_and_the_inverse_finds_it() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        pan, tilt = rng.uniform(-math.pi, math.pi), rng.uniform(0.05, math.pi - 0.05)
        c = ARM.cradle(pan, tilt)
        assert np.linalg.norm(c.p) == pytest.approx(ARM.sphere_radius)
        assert ARM.pose_for_point(c.p) == pytest.approx((pan, tilt), abs=1e-9)


def test_the_cradle_velocity_is_the_derivative_of_its_position() -> None:
    pan, tilt, pv, tv, h = 0.4, 1.2, 1.5, -3.0, 1e-6
    c = ARM.cradle(pan, tilt, pv, tv)
    ahead = ARM.cradle(pan + pv * h, tilt + tv * h).p
    behind = ARM.cradle(pan - pv * h, tilt - tv * h).p
    assert c.v == pytest.approx((ahead - behind) / (2 * h), abs=1e-6)


def test_the_ball_leaves_a_horizontal_arm_braking_harder_than_g_over_r() -> None:
    n = ARM.cradle(0.0, math.pi / 2).n  # up
    brake = lambda alpha: np.array([0.0, 0.0, -P.throw_radius * alpha])  # noqa: E731
    limit = P.g / P.throw_radius  # Eq. 1: 12.4 rad/s²
    assert limit == pytest.approx(12.4, abs=0.05)
    assert contact_force(brake(0.99 * limit), n, P.g) > 0.0
    assert contact_force(brake(1.01 * limit), n, P.g) < 0.0


def _drop(offset: float) -> tuple[bool, float]:
    """A ball dropped from 0.5 m above the resting cradle, `offset` [m] beside its centre."""
    rig = JugglerRig(P, 1e-3)
    hold = float(rig._tilt.model.conservative_torque(math.pi / 2)) / P.tilt_gain  # [V]
    c = rig.cradle
    rig.held = False
    rig.ball = BallState(c.p + np.array([offset, 0.0, 0.5]), np.zeros(3))
    from cellctl.dynamics.juggler.cradle import CatchDetector

    rig._detector = CatchDetector(P.cradle_radius, t_release=-1.0)
    for _ in range(2000):
        out = rig.step(0.0, hold).outcome
        if out is not None:
            return out.caught, out.distance
    raise AssertionError("no outcome")


def test_a_ball_falling_into_the_hoop_is_caught_and_beside_it_missed_by_its_distance() -> None:
    caught, distance = _drop(0.03)
    assert caught and distance == pytest.approx(0.03, abs=2e-3)
    caught, distance = _drop(0.07)
    assert not caught and distance == pytest.approx(0.07, abs=2e-3)


def test_torque_line_is_the_report_line_through_the_gear() -> None:
    line = P.speed_torque(P.tilt_gear)
    assert isinstance(line, TorqueSaturation)
    assert line.tau_max == pytest.approx(0.83 * 1.5) and line.v_max == pytest.approx(24.1 / 1.5)
