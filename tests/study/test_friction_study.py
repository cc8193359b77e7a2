"""The study's findings hold: the table's ordering, the bandwidth limit, the tuner beating the
paper's hand choice, the identification finding the friction the compensator needs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellctl.control.friction_compensation import ModelCompensator
from cellctl.dynamics.dc_motor import ServoAmplifier
from cellctl.study import (
    DitherGrid,
    Rig,
    crs_waist_rig,
    dc_motor_rig,
    four_way,
    held_out,
    identify,
    tune_dither,
)
from cellctl.study.friction_study import pairs_agreeing
from cellctl.study.tuner import evaluate_dithers

PHASES = (0.0, math.pi)


def _ideal(rig: Rig) -> Rig:
    return rig.with_amplifier(ServoAmplifier(1.0, 0, rig.amplifier.torque_limit))


@pytest.fixture(scope="module")
def dc() -> Rig:
    return dc_motor_rig()


@pytest.fixture(scope="module")
def tables(dc: Rig) -> dict[str, dict[str, float]]:
    out = {}
    for name, rig in (("bench", dc), ("ideal", _ideal(dc))):
        rows, _ = four_way(rig, dc.hand_dither, dc.hand_compensator)
        out[name] = {r.controller: r.error_median_pct for r in rows}
        out[name + " rise"] = {r.controller: r.rise_time_s for r in rows}
    return out


def test_the_papers_ordering_holds_with_an_ideal_amplifier_except_pd_against_both(
    tables: dict[str, dict[str, float]],
) -> None:
    e = tables["ideal"]
    # the paper: dither < compensator < PD < both
    assert e["PD + dither"] < e["PD + compensator"] < e["PD"]
    assert e["PD + both"] > e["PD + compensator"]  # dither on the compensator overdoes it
    # The one pair that differs: this PD sticks at about Fs/Kp short of the target, so both
    # still beat it (the paper's PD ended 0.049 % short).
    assert e["PD"] > 20.0 and e["PD + both"] < e["PD"]
    paper = {"PD": 0.0490, "PD + compensator": 0.0052, "PD + dither": 0.0004, "PD + both": 0.148}
    assert pairs_agreeing(e, paper) == (5, 6)
    rise = tables["ideal rise"]
    assert rise["PD + compensator"] < rise["PD + dither"]  # the paper: 0.06 s against 0.11 s
    assert math.isnan(rise["PD"])  # never gets to 90 % of the step


def test_the_bench_amplifier_spoils_the_hand_dither_at_100_hz(
    tables: dict[str, dict[str, float]],
) -> None:
    # 100 Hz through the 120 Hz Butterworth is 0.82 × 1.5 N·m: short of the breakaway
    assert tables["bench"]["PD + dither"] > 2.0 * tables["ideal"]["PD + dither"]
    assert tables["bench"]["PD + compensator"] < tables["bench"]["PD"] / 3.0


def test_dither_beyond_the_amplifier_bandwidth_stops_working(dc: Rig) -> None:
    amplitudes = np.array([1.5, 2.25, 3.0, 1.5, 2.25, 3.0])
    freqs = np.array([50.0, 50.0, 50.0, 250.0, 250.0, 250.0])
    pd = four_way(dc, (0.0, 1.0), dc.hand_compensator)[0][0].error_pct
    bench = evaluate_dithers(dc, amplitudes, freqs, PHASES).mean(axis=1)
    ideal = evaluate_dithers(_ideal(dc), amplitudes, freqs, PHASES).mean(axis=1)
    assert bench[:3].min() < pd / 10 and ideal[:3].min() < pd / 10  # within: both work
    assert bench[3:].min() > 0.5 * pd  # beyond: even 3 N·m arrives as 0.67 N·m
    assert ideal[3:].min() < pd / 10  # the paper's simulation would not see it


def test_the_tuner_beats_the_papers_hand_choice_on_phases_it_never_saw(dc: Rig) -> None:
    grid = DitherGrid.for_rig(dc, n_amplitudes=7, n_frequencies=9)
    tuning = tune_dither(dc, grid=grid, phases=PHASES, best_cells=1, rounds=1)
    c = tuning.choice
    assert c.frequency_hz < dc.amplifier.bandwidth_hz
    hand, tuned = held_out(dc, [dc.hand_dither, (c.amplitude, c.frequency_hz)])
    assert tuned.median_pct < hand.median_pct / 10
    assert tuned.worst_pct < hand.median_pct / 10


def test_identification_finds_the_friction_and_the_compensator_beats_the_hand_one() -> None:
    rig = crs_waist_rig()
    ident = identify(rig)
    kinds = [n["kind"] for n in ident.diagnosis.named]
    assert kinds == ["coulomb"]
    params = ident.diagnosis.named[0]["params"]
    assert params["fc"] == pytest.approx(0.45, rel=0.05)
    assert params["fs"] == pytest.approx(0.60, rel=0.05)
    comp = ModelCompensator.from_axis_model(ident.model)
    rows_id, _ = four_way(rig, rig.hand_dither, comp)
    rows_hand, _ = four_way(rig, rig.hand_dither, rig.hand_compensator)
    assert rows_id[1].error_pct < rows_hand[1].error_pct < rows_id[0].error_pct
