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

from cellctl.effects import AxisModel, Coulomb, CoulombAsymmetric, Delay, Gravity, Viscous
from cellctl.errors import ConfigError
from cellctl.identify import diagnose as diagnose_module
from cellctl.identify.diagnose import DiagnoseOptions, Diagnosis, diagnose
from cellctl.identify.experiments import SimulatedAxis, free_decay, pd_gains, sine_excitation
from cellctl.identify.runaway import refuse_runaway
from cellctl.identify.runs import Run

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


# The juggler's tilt axis (seed 000), the step sweep's and the sine excitation's axis.
TILT = AxisModel(
    name="juggler-tilt",
    input="u",
    coordinate="q",
    inertia=0.0131,
    gain=0.12753,
    effects=(CoulombAsymmetric(fc_pos=0.0156, fc_neg=0.0294), Viscous(b=0.0436)),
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


def _runaway_pd_run(w: float, name: str, seconds: float = 6.0) -> Run:
    """The sine experiment's PD loop (8 Hz) on a tilt axis with a 10 ms input delay it cannot
    bear, without the experiment's own stop: the command grows ×1000 in 6 s."""
    rig = SimulatedAxis(TILT.with_effects((*TILT.effects, Delay(seconds=0.01))), DT, QUANTUM)
    kp, kd = pd_gains(TILT.inertia, TILT.gain, 8.0)
    n = round(seconds / DT)
    t = np.arange(n) * DT
    u, q = np.zeros(n), np.zeros(n)
    q[0] = rig.reset(0.0)
    v_est, alpha = 0.0, DT / (DT + 1.0 / (2 * math.pi * 60.0))  # the experiment's 60 Hz
    for k in range(n):
        if k:
            v_est += alpha * ((q[k] - q[k - 1]) / DT - v_est)
        u[k] = kp * (math.sin(w * t[k]) - q[k]) + kd * (w * math.cos(w * t[k]) - v_est)
        if k + 1 < n:
            q[k + 1] = rig.step(float(u[k]))
    return Run(name, t, u, q)


def test_a_run_whose_loop_runs_away_is_refused_by_name() -> None:
    # Before, such runs were "diagnosed": inertia ×2000, drag_quadratic 167, Coulomb 4.4 N·m.
    # The review's runs (sine at 1, 2, 5 rad/s, 6 s each), reproduced to the printed digits.
    runs = [_runaway_pd_run(w, f"sine_{i:02d}") for i, w in enumerate((1.0, 2.0, 5.0))]
    assert np.max(np.abs(runs[2].u)) > 1e5
    with pytest.raises(ConfigError, match=r"run sine_00: its input grows .* runs away"):
        diagnose(TILT, runs)


def test_a_runaway_whose_peaks_dip_once_is_refused() -> None:
    """A beating loop's envelope dips: the runaway's eighth tenth at 0.3 of its swing. Before,
    peaks that fell once were taken for an excitation, however far they grew."""
    run = _runaway_pd_run(1.0, "beating")
    eighth = slice(7 * len(run) // 10, 8 * len(run) // 10)
    u = run.u.copy()
    u[eighth] *= 0.3
    with pytest.raises(ConfigError, match=r"run beating: its input grows .* runs away"):
        refuse_runaway(Run(run.name, run.t, u, run.q))


def _held_input(u: np.ndarray) -> Run:
    t = np.arange(u.size) * DT
    return Run("held", t, u, np.zeros(u.size))


@pytest.mark.parametrize(
    "u",
    [
        # A quasi-static ramp to 1 V after a 1 mV pre-load: refused before, as its peaks rose
        # tenth by tenth to 1000 times the first.
        np.concatenate([np.full(600, 1e-3), np.linspace(0.0, 1.0, 5400)]),
        # A breakaway test: a 10 mV pre-load, then the level held: refused before (×200).
        np.concatenate([np.full(3600, 0.01), np.full(2400, 2.0)]),
    ],
    ids=["ramp after a pre-load", "level after a pre-load"],
)
def test_an_input_that_grows_but_not_without_bound_is_not_a_runaway(u: np.ndarray) -> None:
    refuse_runaway(_held_input(u))


def test_whether_the_runs_have_input_is_decided_once_for_the_fit_and_the_polish(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A free decay beside a forced run: the input acts, so gain moves are offered, and the fit
    and the polish are told so. Before, each decided over its own blocks or windows (the fit
    over the fit blocks, the polish over the windows it picked), and could hold the inertia
    while the moves freed the gain."""
    pendulum = SimulatedAxis(PENDULUM, DT, QUANTUM)
    kp, kd = pd_gains(PENDULUM.inertia, PENDULUM.gain, 4.0)
    runs = [
        free_decay(pendulum, 1.0, 8.0, name="decay"),
        *sine_excitation(pendulum, [3.0], 0.5, seconds_each=8.0, kp=kp, kd=kd),
    ]
    told: list[object] = []
    real_fit, real_polish = diagnose_module.fit, diagnose_module.polish

    def fit(*args: Any, **kwargs: Any) -> Any:
        told.append(kwargs.get("unforced"))
        return real_fit(*args, **kwargs)

    def polish(*args: Any, **kwargs: Any) -> Any:
        told.append(kwargs.get("unforced"))
        return real_polish(*args, **kwargs)

    monkeypatch.setattr(diagnose_module, "fit", fit)
    monkeypatch.setattr(diagnose_module, "polish", polish)
    d = diagnose(PENDULUM.without("coulomb"), runs, DiagnoseOptions(max_moves=1))
    assert told and set(told) == {False}, told
    assert np.isfinite(d.gap_after)


def test_the_fit_holds_the_inertia_only_when_told_the_runs_have_no_input() -> None:
    """The fit takes the decision it is given, not one of its own over the block it sees."""
    kp, kd = pd_gains(TILT.inertia, TILT.gain, 8.0)
    runs = sine_excitation(
        SimulatedAxis(TILT, DT, QUANTUM), [1.0, 5.0], 1.0, seconds_each=8.0, kp=kp, kd=kd
    )
    given = TILT.replace(inertia=2.0 * TILT.inertia)
    train, _ = diagnose_module.prepare(runs, DiagnoseOptions()).fit_data(given, 0)
    held = diagnose_module.fit(given, train, diagnose_module.REFIT, unforced=True).model
    fitted = diagnose_module.fit(given, train, diagnose_module.REFIT, unforced=False).model
    assert held.inertia == given.inertia
    assert fitted.inertia != given.inertia
