"""The pen-on-palette contact model and the pen holder's force sensor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellctl.errors import ConfigError
from cellctl.sensors.contact import ContactSpec, PenContact
from cellctl.sensors.force import ForceSensorSpec, SimulatedForceSensor

SPEC = ContactSpec(stiffness=1000.0, damping=5.0, friction=0.3, slip_velocity=1e-3)


def test_no_force_off_the_paper() -> None:
    c = PenContact(SPEC).force([0.01, 0.0, 0.0005], [0.05, 0.0, -0.01])
    assert c.normal == 0.0 and not c.F_P.any() and c.penetration < 0


def test_spring_and_damper_push_back_along_the_normal() -> None:
    contact = PenContact(SPEC)
    assert contact.force([0, 0, -0.001], np.zeros(3)).normal == pytest.approx(1.0)
    pressing = contact.force([0, 0, -0.001], [0, 0, -0.02]).normal  # moving in: more force
    assert pressing == pytest.approx(1.0 + 5.0 * 0.02)
    # Lifting off fast: the damper would pull; a contact only pushes.
    assert contact.force([0, 0, -0.0001], [0, 0, 0.5]).normal == 0.0


def test_coulomb_friction_opposes_sliding_and_ramps_below_slip() -> None:
    contact = PenContact(SPEC)
    c = contact.force([0, 0, -0.002], [0.03, -0.04, 0.0])
    assert c.F_P[2] == pytest.approx(2.0)
    drag = c.F_P[:2]
    assert np.linalg.norm(drag) == pytest.approx(0.3 * 2.0)
    assert drag @ np.array([0.03, -0.04]) < 0
    slow = contact.force([0, 0, -0.002], [0.5e-3, 0.0, 0.0]).F_P[0]
    assert slow == pytest.approx(-0.3 * 2.0 * 0.5)


@pytest.mark.parametrize("field", ["stiffness", "slip_velocity"])
def test_contact_needs_positive_stiffness_and_slip(field: str) -> None:
    with pytest.raises(ConfigError, match="must be > 0"):
        ContactSpec(**{field: 0.0})  # type: ignore[arg-type]


def test_contact_rejects_negative_and_non_numbers() -> None:
    with pytest.raises(ConfigError, match="friction"):
        ContactSpec(friction=-0.1)
    with pytest.raises(ConfigError, match="expected a number"):
        ContactSpec(damping="5")  # type: ignore[arg-type]


def test_force_sensor_reads_the_axial_compression() -> None:
    sensor = SimulatedForceSensor(ForceSensorSpec(noise_n=0.0, bias_n=0.05))
    approach = np.array([0.0, 0.0, -1.0])  # the pen points down
    F = np.array([0.2, 0.0, 1.5])  # the palette pushes up, friction sideways
    s = sensor.measure(0.1, F, approach)
    assert s.axial == pytest.approx(1.55)
    assert s.available == pytest.approx(0.101)
    tilted = np.array([math.sin(0.1), 0.0, -math.cos(0.1)])
    assert sensor.measure(0.2, F, tilted).axial == pytest.approx(
        1.5 * math.cos(0.1) - 0.2 * math.sin(0.1) + 0.05
    )


def test_force_sensor_noise() -> None:
    sensor = SimulatedForceSensor(ForceSensorSpec(noise_n=0.02, seed=3))
    readings = np.array(
        [sensor.measure(k * 1e-3, [0, 0, 1.0], [0, 0, -1]).axial for k in range(5000)]
    )
    assert np.std(readings) == pytest.approx(0.02, rel=0.05)
    assert np.mean(readings) == pytest.approx(1.0, abs=2e-3)


def test_force_spec_errors_name_the_field() -> None:
    with pytest.raises(ConfigError, match="rate_hz"):
        ForceSensorSpec(rate_hz=-1.0)
    with pytest.raises(ConfigError, match="noise_n"):
        ForceSensorSpec(noise_n=-0.1)
