"""The juggler's controllers: the report's lead, its discretization and margins; one throw
caught by the servo on the simulated rig, vertical and forward (the cradle really goes there)."""

from __future__ import annotations

import numpy as np
import pytest

from cellctl.control.juggler.lead import (
    Lead,
    continuous_margins,
    describe,
    discrete_margins,
    plant,
)
from cellctl.control.juggler.thrower import (
    ControllerSettings,
    ThrowController,
    default_tilt_gains,
    run_throw,
)
from cellctl.dynamics.juggler.encoder import Encoder
from cellctl.dynamics.juggler.parameters import RigParameters
from cellctl.dynamics.juggler.rig import JugglerRig, RigModels
from cellctl.planning.juggler import check, forward_goal, plan_ruckig, vertical_goal

P = RigParameters()


def test_the_report_lead_discretizes_to_its_printed_c_of_z() -> None:
    cd = Lead().discrete(1e-3)  # C(z) = 80·(6.406 z − 6.391)/(z − 0.9845)
    assert cd.b0 / 80 == pytest.approx(6.406, abs=5e-4)
    assert cd.b1 / 80 == pytest.approx(-6.391, abs=5e-4)
    assert cd.a1 == pytest.approx(-0.9845, abs=1e-4)


def test_an_infinite_margin_is_printed_without_a_crossover_frequency() -> None:
    """Before: "gain margin inf dB at nan rad/s" (a continuous lead's phase never reaches
    −180° on this plant, so there is no frequency to name)."""
    text = describe(Lead(), 1e-3)
    assert "nan" not in text
    assert "continuous: gain margin inf dB (phase never −180°)" in text
    assert "discrete: gain margin -2.50 dB at 171.4 rad/s" in text


def test_the_report_margins_and_what_sampling_does_to_them() -> None:
    assert continuous_margins(Lead()).phase_margin_deg == pytest.approx(4.27, abs=0.05)
    sampled = discrete_margins(Lead(), 1e-3)
    assert sampled.phase_margin_deg < 0.0  # unstable on the ZOH-sampled plant
    num, den = plant()
    # closed-loop poles of the sampled report loop: one outside the unit circle
    from scipy import signal

    gn, gd, _ = signal.cont2discrete((num, den), 1e-3, method="zoh")
    cd = Lead().discrete(1e-3)
    cl = np.polyadd(
        np.polymul([1.0, cd.a1], np.ravel(gd)), np.polymul([cd.b0, cd.b1], np.ravel(gn))
    )
    assert np.max(np.abs(np.roots(cl))) > 1.0
    ours = default_tilt_gains().lead
    assert ours is not None
    m = discrete_margins(ours, 1e-3, delay=1)
    assert m.phase_margin_deg > 45.0 and m.gain_margin_db > 12.0


def _throw(goal_kind: str) -> tuple[bool, float, np.ndarray, np.ndarray]:
    rig = JugglerRig(P, 1e-3)
    ctl = ThrowController(P, ControllerSettings(), 1e-3, RigModels.nominal(P))
    rng = np.random.default_rng(0)
    enc = Encoder(P.encoder_quantum, 0.0, rng), Encoder(P.encoder_quantum, 0.0, rng)
    goal = (
        vertical_goal(rig.arm, 1.0, P.g)
        if goal_kind == "vertical"
        else forward_goal(rig.arm, 1.0, P.g)
    )
    plan = plan_ruckig(goal)
    check(plan, P).require()
    result = run_throw(rig, ctl, plan, *enc)
    return result.caught, result.distance, result.landing, rig.cradle.p


@pytest.mark.parametrize("kind", ["vertical", "forward"])
def test_one_throw_is_caught_where_the_cradle_went(kind: str) -> None:
    caught, distance, landing, cradle = _throw(kind)
    assert caught, distance
    assert np.linalg.norm(landing - cradle) <= P.cradle_radius + 0.01  # the cradle is there
    if kind == "forward":
        assert cradle[0] < -0.7  # on the other side of the pan axis
