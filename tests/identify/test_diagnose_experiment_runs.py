"""The discrepancy workflow on the runs of `cellctl experiment`: one effect hidden at a time.

The runs are made in-process by the identification experiments (free decay, step sweep, sine)
on a simulated rig whose "true" model holds an effect the given model lacks, as
docs/discrepancy.md's "Identification experiments" describes; each test says what the diagnosis
must name, or — where that experiment's data cannot tell two effects apart — what it must say
instead of a guess.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from cellctl.effects import AxisModel, Coulomb, Gravity, Viscous
from cellctl.identify.diagnose import Diagnosis, diagnose
from cellctl.identify.experiments import SimulatedAxis, free_decay

DT = 1e-3  # [s]
QUANTUM = 2 * math.pi / 4096  # [rad]

# A small pendulum, the free decay's axis (docs/discrepancy.md: the pendulum thesis, seed 001).
PENDULUM = AxisModel(
    name="pendulum",
    input="volts",
    coordinate="theta",
    inertia=0.01,
    gain=1.0,
    effects=(Gravity(mgl=0.2), Viscous(b=0.002), Coulomb(fc=0.003)),
)


def _free_decay_without_coulomb() -> Diagnosis:
    """The pendulum's free decay from 1 rad (the CLI's default run), given no Coulomb term."""
    run = free_decay(SimulatedAxis(PENDULUM, DT, QUANTUM), 1.0, 20.0)
    return diagnose(PENDULUM.without("coulomb"), [run])


JOBS: dict[str, tuple[Any, tuple[Any, ...]]] = {
    "free_decay_coulomb": (_free_decay_without_coulomb, ()),
}


def _kinds(d: Diagnosis) -> list[str]:
    return [n["kind"] for n in d.named]


@pytest.mark.jobs("free_decay_coulomb")
def test_a_free_decay_names_the_missing_coulomb_term(job: Any) -> None:
    # With u ≡ 0 every equation-error fit used to fail (the input column is zero, so no
    # inertia came out), nothing could be added, and the re-fit raised the viscous term instead.
    # Gravity's q0, re-fitted by 0.004 rad, is not a correction (it was named against a floor
    # of 5 % of mgl, in N·m).
    d = job("free_decay_coulomb")
    assert _kinds(d) == ["coulomb"], d.named
    params = d.named[0]["params"]
    assert params["fc"] == pytest.approx(0.003, rel=0.20)
    # The turning points of the slow late swings hold the encoder still under up to 0.01 N·m of
    # gravity; taken for a breakaway they made fs 3.4 times the truth, predicting no better.
    assert params["fs"] == pytest.approx(0.003, rel=0.20)
    assert d.dropped == []
    assert d.gap_after < 0.7 * d.gap_before


@pytest.mark.jobs("free_decay_coulomb")
def test_a_free_decay_proposes_nothing_that_acts_through_the_input(job: Any) -> None:
    # A run without input cannot see the gain, a delay, a deadzone or a saturation.
    moves = [m["move"] for m in job("free_decay_coulomb").history]
    assert not any(word in m for m in moves for word in ("gain", "delay", "deadzone", "satur"))
    assert np.isfinite(job("free_decay_coulomb").gap_after)
