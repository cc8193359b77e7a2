"""What the diagnosis names as corrected: a re-fitted parameter is named only when it moved by
more than SIGNIFICANT, an angle by its physical (wrapped) change against ANGLE_SCALE."""

from __future__ import annotations

import pytest

from cellctl.effects import AxisModel, Gravity, Viscous
from cellctl.identify.diagnose import _name_changes


def _pendulum(mgl: float, q0: float) -> AxisModel:
    return AxisModel("pendulum", "u", "q", 0.01, 1.0, (Gravity(mgl=mgl, q0=q0), Viscous(b=0.002)))


def _named(given: AxisModel, final: AxisModel) -> list[str]:
    return [n["kind"] for n in _name_changes(given, final)[1]]


def test_an_equilibrium_across_pi_is_not_a_correction() -> None:
    """A fitted q0 lies in (−π, π]: 3.10 → −3.10 rad is 0.08 rad, not 6.2 (it was named)."""
    given = _pendulum(0.2, 3.10)
    corrected, named, _ = _name_changes(given, _pendulum(0.2, -3.10))
    assert named == [] and corrected == given


@pytest.mark.parametrize("q0", [0.0, 3.0, -3.0])
def test_a_shift_of_the_equilibrium_is_named_alike_wherever_it_is(q0: float) -> None:
    """0.25 rad is named at q0 = 0 and at 3 rad alike (at 3 rad it was judged against 3 rad)."""
    assert _named(_pendulum(0.2, q0), _pendulum(0.2, q0 + 0.25)) == ["gravity"]
    assert _named(_pendulum(0.2, q0), _pendulum(0.2, q0 + 0.05)) == []


def test_the_angle_does_not_set_the_floor_of_the_other_parameters() -> None:
    """mgl 0.01 → 0.012 N·m (+20 %) is named beside q0 = 3 rad: with q0 in the kind's scale
    the floor had been 5 % of 3, so the change counted as 1.3 %."""
    assert _named(_pendulum(0.01, 3.0), _pendulum(0.012, 3.0)) == ["gravity"]
    assert _named(_pendulum(0.01, 3.0), _pendulum(0.0105, 3.0)) == []
