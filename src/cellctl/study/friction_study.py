"""`cellctl study friction-compensation`: the dither paper's study (seed 002) on a rig.

1. The four-way table (PD; PD + compensator; PD + dither; PD + both) with the paper's hand
   choices, beside the paper's Table 1: on the bench (its 120 Hz amplifier), with the amplifier
   ideal (the paper's simulation had none) and, on the DC motor, with the gains as printed.
2. The amplitude × frequency map of dither effectiveness, 0.1–1000 Hz, with the bench's
   amplifier and with an ideal one: where they part is the bandwidth limit.
3. The compensator from an identified model: the discrepancy workflow on a short ramp
   experiment of the rig (or a model file given with --model).
4. The tuner: the dither with the lowest steady-state error (the map is its coarse grid), judged
   against the paper's hand choice on dither phases the search never used; and the dither tuned
   with the identified compensator on ("both").
5. On the CRS waist, the rig checked against the full arm (JointServo's hook on ArmPlant).

Every simulation is a batch of independent step responses (cellctl.study.bench).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cellctl.control.friction_compensation import Dither, FrictionCompensation, ModelCompensator
from cellctl.dynamics.dc_motor import ServoAmplifier
from cellctl.effects import AxisModel
from cellctl.geometry import Array
from cellctl.study.bench import StepResponses, step_responses
from cellctl.study.rigs import PAPER_GAINS, Rig
from cellctl.study.tuner import (
    HELD_OUT_PHASES,
    TUNING_PHASES,
    DitherGrid,
    DitherTuning,
    evaluate_dithers,
    held_out,
    tune_dither,
)

CONTROLLERS = ("PD", "PD + compensator", "PD + dither", "PD + both")
WELL = 3.0  # [-] dither "works well" at a frequency within this factor of the map's best error
PAPER_TABLE = {  # seed 002, Table 1 (simulation): steady-state error [%], rise time [s]
    "PD": (0.0490, 0.11),
    "PD + compensator": (0.0052, 0.06),
    "PD + dither": (0.0004, 0.11),
    "PD + both": (0.1480, 0.09),
}


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class Row:
    controller: str
    error_pct: float  # [%] at dither phase 0 (the paper's sine)
    error_median_pct: float  # [%] median over the held-out phases (= error_pct without dither)
    error_range_pct: tuple[float, float]  # [%] min, max over them
    rise_time_s: float  # [s] 10 → 90 % of the step at phase 0, NaN if never reached
    rise_time_final_s: float  # [s] 10 → 90 % of the final value

    def to_dict(self) -> dict[str, Any]:
        paper_e, paper_r = PAPER_TABLE[self.controller]
        return {
            "controller": self.controller,
            "error_pct": self.error_pct,
            "error_median_pct": self.error_median_pct,
            "error_range_pct": list(self.error_range_pct),
            "rise_time_s": _finite(self.rise_time_s),
            "rise_time_final_s": _finite(self.rise_time_final_s),
            "paper_error_pct": paper_e,
            "paper_rise_time_s": paper_r,
        }


def four_way(
    rig: Rig, dither: tuple[float, float], compensator: ModelCompensator, *, keep: bool = False
) -> tuple[list[Row], StepResponses]:
    """The table's four rows; dithered rows at phase 0 and over the held-out phases.

    The returned responses' first four columns are the rows at phase 0.
    """
    phases = (0.0, *HELD_OUT_PHASES)
    n = len(phases)
    amp = np.array([0.0, 0.0] + [dither[0]] * (2 * n))
    on = np.array([0.0, 1.0] + [0.0] * n + [1.0] * n)
    ph = np.array([0.0, 0.0, *phases, *phases])
    # Order the batch so that columns 0..3 are PD, comp, dither@0, both@0.
    idx = np.array([0, 1, 2, 2 + n, *range(3, 2 + n), *range(3 + n, 2 + 2 * n)])
    comp = FrictionCompensation(
        Dither(amp[idx], dither[1], ph[idx]), compensator.with_scale(on[idx])
    )
    r = step_responses(rig, comp, len(idx), keep=keep)
    groups = [[0], [1], [2, *range(4, 3 + n)], [3, *range(3 + n, 2 + 2 * n)]]
    rows = []
    for name, g in zip(CONTROLLERS, groups, strict=True):
        e = r.error_pct[g]
        spread = e[1:] if len(g) > 1 else e
        rows.append(
            Row(
                name,
                float(e[0]),
                float(np.median(spread)),
                (float(spread.min()), float(spread.max())),
                float(r.rise_time[g[0]]),
                float(r.rise_time_final[g[0]]),
            )
        )
    return rows, r


def ordering(values: dict[str, float]) -> list[str]:
    """Controllers from the lowest value to the highest (NaN last)."""
    return sorted(values, key=lambda k: (not math.isfinite(values[k]), values[k]))


def pairs_agreeing(ours: dict[str, float], paper: dict[str, float]) -> tuple[int, int]:
    """(agreeing, compared) pairs of controllers whose order matches the paper's; ties skipped."""
    names = list(paper)
    agree = total = 0
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            if paper[a] == paper[b] or ours[a] == ours[b]:
                continue
            if not (math.isfinite(ours[a]) and math.isfinite(ours[b])):
                continue
            total += 1
            agree += (ours[a] < ours[b]) == (paper[a] < paper[b])
    return agree, total


def _table_report(rows: list[Row], what: str) -> dict[str, Any]:
    err = {r.controller: r.error_median_pct for r in rows}
    rise = {r.controller: r.rise_time_s for r in rows}
    paper_err = {k: v[0] for k, v in PAPER_TABLE.items()}
    paper_rise = {k: v[1] for k, v in PAPER_TABLE.items()}
    e_agree, e_total = pairs_agreeing(err, paper_err)
    r_agree, r_total = pairs_agreeing(rise, paper_rise)
    return {
        "what": what,
        "rows": [r.to_dict() for r in rows],
        "error_ordering": ordering(err),
        "paper_error_ordering": ordering(paper_err),
        "error_ordering_reproduced": ordering(err) == ordering(paper_err),
        "error_pairs_agreeing": [e_agree, e_total],
        "rise_ordering": ordering(rise),
        "paper_rise_ordering": ordering(paper_rise),
        "rise_pairs_agreeing": [r_agree, r_total],
    }


@dataclass
class StudyResult:
    """The report (JSON-ready) and the arrays the figure is drawn from."""

    rig: Rig
    report: dict[str, Any]
    responses: StepResponses  # bench, hand choices, columns 0..3 = the four rows at phase 0
    grid: DitherGrid
    map_pct: Array  # (na, nf) [%] bench amplifier, mean over the tuning phases
    map_ideal_pct: Array  # (na, nf) [%] ideal amplifier
    tuning: DitherTuning
    timings: dict[str, float] = field(default_factory=dict)


def _rig_report(rig: Rig) -> dict[str, Any]:
    return {
        "name": rig.name,
        "truth": rig.truth.to_dict(),
        "breakaway_nm": rig.breakaway,
        "amplifier": {
            "bandwidth_hz": rig.amplifier.bandwidth_hz,
            "order": rig.amplifier.order,
            "torque_limit_nm": rig.amplifier.torque_limit,
        },
        "encoder_counts_per_rev": rig.encoder.counts_per_rev,
        "kp": rig.kp,
        "kd": rig.kd,
        "dt_s": rig.dt,
        "substeps": rig.substeps,
        "step_deg": math.degrees(rig.step),
        "seconds": rig.seconds,
        "settle_s": rig.settle,
        "hand_dither": {"amplitude_nm": rig.hand_dither[0], "frequency_hz": rig.hand_dither[1]},
        "hand_compensator": [e.to_dict() for e in rig.hand_compensator.effects],
    }


@dataclass(frozen=True)
class StudyOptions:
    """Grid sizes of the map and the tuner (the defaults are the study's; `quick()` is for smoke
    tests: a coarser map and one refinement round)."""

    n_amplitudes: int = 17
    n_frequencies: int = 25
    both_amplitudes: int = 9  # the grid of the dither tuned with the compensator on
    both_frequencies: int = 13
    best_cells: int = 3
    rounds: int = 2
    phases: tuple[float, ...] = TUNING_PHASES  # [rad] dither phases each setting is scored on

    @classmethod
    def quick(cls) -> StudyOptions:
        return cls(7, 9, 5, 5, 1, 1, (0.0, math.pi))


def run_study(
    rig: Rig,
    *,
    model: AxisModel | None = None,
    options: StudyOptions | None = None,
    progress: bool = False,
) -> StudyResult:
    """The whole study on `rig`; `model` (an identified AxisModel) skips the identification."""
    opts = options or StudyOptions()
    from tqdm import tqdm

    timings: dict[str, float] = {}
    start = last = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal last
        now = time.perf_counter()
        timings[name] = now - last
        last = now

    ideal = rig.with_amplifier(
        ServoAmplifier(rig.amplifier.bandwidth_hz, 0, rig.amplifier.torque_limit)
    )
    rows, responses = four_way(rig, rig.hand_dither, rig.hand_compensator, keep=True)
    rows_ideal, _ = four_way(ideal, rig.hand_dither, rig.hand_compensator)
    tables = {
        "bench": _table_report(rows, f"the bench: {rig.amplifier.bandwidth_hz:g} Hz amplifier"),
        "ideal_amplifier": _table_report(rows_ideal, "amplifier ideal, as the paper simulated"),
    }
    if rig.name == "dc-motor":
        printed, _ = four_way(rig.with_gains(*PAPER_GAINS), rig.hand_dither, rig.hand_compensator)
        tables["gains_as_printed"] = _table_report(
            printed, f"Kp, Kd = {PAPER_GAINS} as printed, in N·m/rad, N·m·s/rad"
        )
    lap("table")

    grid = DitherGrid.for_rig(rig, n_amplitudes=opts.n_amplitudes, n_frequencies=opts.n_frequencies)
    A, F = np.meshgrid(grid.amplitudes, grid.frequencies_hz, indexing="ij")
    shape = A.shape
    n_map = 2 * A.size * len(opts.phases)
    with tqdm(total=n_map, desc=f"dither map {rig.name}", disable=not progress, leave=False) as bar:
        map_pct = evaluate_dithers(rig, A.ravel(), F.ravel(), opts.phases, progress=bar.update)
        map_pct = map_pct.mean(axis=1).reshape(shape)
        map_ideal = evaluate_dithers(ideal, A.ravel(), F.ravel(), opts.phases, progress=bar.update)
        map_ideal = map_ideal.mean(axis=1).reshape(shape)
    lap("map")

    if model is None:
        from cellctl.study.identification import identify

        ident = identify(rig)
        identified, ident_report = ident.model, ident.report()
    else:
        identified, ident_report = model, {"model": model.to_dict(), "loaded": True}
    compensator = ModelCompensator.from_axis_model(identified)
    lap("identification")

    tuning = tune_dither(
        rig,
        grid=grid,
        coarse_pct=map_pct,
        phases=opts.phases,
        best_cells=opts.best_cells,
        rounds=opts.rounds,
        progress=progress,
    )
    hand, tuned = held_out(
        rig, [rig.hand_dither, (tuning.choice.amplitude, tuning.choice.frequency_hz)]
    )
    lap("tuner")

    tuning_both = tune_dither(
        rig,
        grid=DitherGrid.for_rig(
            rig, n_amplitudes=opts.both_amplitudes, n_frequencies=opts.both_frequencies
        ),
        best_cells=opts.best_cells,
        rounds=opts.rounds,
        phases=opts.phases,
        compensator=compensator,
        progress=progress,
    )
    both_choice = (tuning_both.choice.amplitude, tuning_both.choice.frequency_hz)
    hand_both, tuned_both = held_out(rig, [rig.hand_dither, both_choice], compensator=compensator)
    rows_tuned, _ = four_way(
        rig, (tuning.choice.amplitude, tuning.choice.frequency_hz), compensator
    )
    # "both" with the dither tuned for the compensator, not the dither tuned alone
    rows_tuned_both, _ = four_way(rig, both_choice, compensator)
    rows_tuned[3] = rows_tuned_both[3]
    tables["tuned"] = _table_report(
        rows_tuned, "identified compensator; dither tuned alone, and tuned with it for 'both'"
    )
    lap("tuner, with the compensator")

    report: dict[str, Any] = {
        "rig": _rig_report(rig),
        "paper_table": {
            k: {"error_pct": v[0], "rise_time_s": v[1]} for k, v in PAPER_TABLE.items()
        },
        "tables": tables,
        "metrics": {
            "error_pct": f"mean |q_ref − q| over the last {rig.settle:g} s of a {rig.seconds:g} s "
            "step response, true position, over the step; 'error_median_pct' is the median over "
            f"{len(HELD_OUT_PHASES)} dither phases (π/8 + k·π/4), 'error_pct' at phase 0",
            "rise_time_s": "10 % → 90 % of the commanded step, first crossings (null: never)",
            "rise_time_final_s": "10 % → 90 % of the final value (MATLAB stepinfo)",
        },
        "map": {
            "amplitudes_nm": grid.amplitudes.tolist(),
            "frequencies_hz": grid.frequencies_hz.tolist(),
            "error_pct": map_pct.tolist(),
            "ideal_amplifier_error_pct": map_ideal.tolist(),
            "amplifier_gain": rig.amplifier.response(grid.frequencies_hz).tolist(),
            "nyquist_hz": 0.5 / rig.dt,
            "phases": list(opts.phases),
            "effective": _effective_band(grid, map_pct, map_ideal, rig),
        },
        "identification": ident_report,
        "tuner": {
            "method": f"coarse grid (the map, {opts.n_amplitudes} × {opts.n_frequencies}) over "
            f"{len(opts.phases)} dither phases (k·π/4), then 5 × 5 refinement around the "
            f"{opts.best_cells} best cells, then {opts.rounds - 1} more round(s) around the best "
            "with half the span",
            "choice": tuning.choice._asdict(),
            "evaluations": len(tuning.refined) + tuning.coarse_pct.size,
            "held_out": {"hand": hand._asdict(), "tuned": tuned._asdict()},
            "beats_hand": tuned.median_pct < hand.median_pct,
            "improvement": hand.median_pct / max(tuned.median_pct, 1e-12),
            "with_compensator": {
                "choice": tuning_both.choice._asdict(),
                "held_out": {"hand": hand_both._asdict(), "tuned": tuned_both._asdict()},
                "beats_hand": tuned_both.median_pct < hand_both.median_pct,
            },
        },
    }
    if rig.name == "crs-waist":
        from cellctl.study.arm_check import arm_check

        check = arm_check(rig, rig.hand_compensator, rig.hand_dither)
        report["full_arm_check"] = {
            "what": "JointServo(compensation=…) on ArmPlant, all joints servoed, vs the waist "
            "rig with its amplifier ideal (ArmPlant has none); hand choices, phase 0",
            "settings": check.settings,
            "arm_error_pct": check.arm_error_pct,
            "rig_error_pct": check.rig_error_pct,
        }
        lap("full-arm check")
    timings["total"] = time.perf_counter() - start
    report["seconds"] = timings
    return StudyResult(rig, report, responses, grid, map_pct, map_ideal, tuning, timings)


def _effective_band(grid: DitherGrid, bench: Array, ideal: Array, rig: Rig) -> dict[str, Any]:
    """Per frequency, the best error over the amplitudes; the frequencies where dither works.

    "works": the best amplitude at least halves PD's error (amplitude 0 is PD); "works well":
    it comes within WELL× of the map's best.
    """
    f = grid.frequencies_hz

    def band(data: Array) -> dict[str, Any]:
        best = data.min(axis=0)
        works = f[best <= 0.5 * float(data[0].mean())]
        well = f[best <= WELL * float(best.min())]
        return {
            "best_error_pct_per_frequency": best.tolist(),
            "best_amplitude_nm_per_frequency": grid.amplitudes[data.argmin(axis=0)].tolist(),
            "works_hz": [float(x) for x in works],
            "works_well_hz": [float(x) for x in well],
            "works_range_hz": [float(works.min()), float(works.max())] if works.size else None,
            "works_well_range_hz": [float(well.min()), float(well.max())],
        }

    return {
        "criteria": "works: the best amplitude at that frequency at least halves PD's error; "
        f"works well: it is within {WELL:g}× of the map's best",
        "bench": band(bench),
        "ideal_amplifier": band(ideal),
        "amplifier_bandwidth_hz": rig.amplifier.bandwidth_hz,
    }
