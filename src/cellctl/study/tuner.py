"""The automatic tuner: the dither with the lowest steady-state error for a rig, and the
compensator from an identified model.

Dither: a coarse grid of amplitude × frequency (the study's map), then refinement around the best
cells on finer local grids, twice. Each setting is scored by its mean steady-state error over a
few dither phases, since where a sticking axis ends depends on the phase the sine meets it
with; the choice is then judged on other phases that the search never saw (`held_out`).

Compensator: `ModelCompensator.from_axis_model` of the model `cellctl model diagnose --out`
writes (or `identification.identify` returns).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

from cellctl.control.friction_compensation import Dither, FrictionCompensation, ModelCompensator
from cellctl.geometry import Array
from cellctl.study.bench import step_responses
from cellctl.study.rigs import Rig

TUNING_PHASES = tuple(k * math.pi / 4.0 for k in range(8))  # [rad]
HELD_OUT_PHASES = tuple(math.pi / 8.0 + k * math.pi / 4.0 for k in range(8))  # [rad]
MAX_BATCH = 2048  # settings per simulation batch (memory: the trace is float32 N × B)


@dataclass(frozen=True)
class DitherGrid:
    """Amplitudes × frequencies of the coarse search (and of the study's map)."""

    amplitudes: Array  # (na,) [N·m]
    frequencies_hz: Array  # (nf,) [Hz], increasing, log-spaced

    @classmethod
    def for_rig(
        cls, rig: Rig, *, n_amplitudes: int = 17, n_frequencies: int = 25, top: float = 2.0
    ) -> DitherGrid:
        """0…top × the rig's breakaway (within its torque limit), 0.1…1000 Hz log-spaced."""
        a_max = min(top * rig.breakaway, rig.amplifier.torque_limit)
        return cls(np.linspace(0.0, a_max, n_amplitudes), np.geomspace(0.1, 1000.0, n_frequencies))


class DitherScore(NamedTuple):
    amplitude: float  # [N·m]
    frequency_hz: float  # [Hz]
    error_pct: float  # [%] mean steady-state error over the phases it was scored on
    worst_pct: float  # [%] the largest of them


def evaluate_dithers(
    rig: Rig,
    amplitudes: Array,
    frequencies_hz: Array,
    phases: tuple[float, ...] = TUNING_PHASES,
    *,
    compensator: ModelCompensator | None = None,
    progress: Callable[[int], None] | None = None,
) -> Array:
    """Steady-state errors [%] (K, P) of K settings (amplitudes (K,), frequencies (K,)) × phases."""
    a = np.repeat(np.asarray(amplitudes, float), len(phases))
    f = np.repeat(np.asarray(frequencies_hz, float), len(phases))
    p = np.tile(np.asarray(phases, float), len(amplitudes))
    out = np.empty(a.size)
    for start in range(0, a.size, MAX_BATCH):
        sl = slice(start, min(start + MAX_BATCH, a.size))
        comp = FrictionCompensation(Dither(a[sl], f[sl], p[sl]), compensator)
        out[sl] = step_responses(rig, comp, sl.stop - sl.start).error_pct
        if progress is not None:
            progress(sl.stop - sl.start)
    return out.reshape(len(amplitudes), len(phases))


class DitherTuning(NamedTuple):
    """What the tuner did and chose."""

    grid: DitherGrid
    coarse_pct: Array  # (na, nf) [%] mean error over the tuning phases on the coarse grid
    refined: list[DitherScore]  # every refinement point, in evaluation order
    choice: DitherScore  # the lowest mean error seen


def tune_dither(
    rig: Rig,
    *,
    grid: DitherGrid | None = None,
    coarse_pct: Array | None = None,
    compensator: ModelCompensator | None = None,
    phases: tuple[float, ...] = TUNING_PHASES,
    best_cells: int = 3,
    rounds: int = 2,
    points: int = 5,
    progress: bool = False,
) -> DitherTuning:
    """The dither (amplitude, frequency) with the lowest mean steady-state error on `rig`.

    `coarse_pct` lets a caller that already evaluated the grid (the study's map) pass it in.
    Refinement: around each of the `best_cells` coarse cells a points × points grid spanning one
    coarse step either way (amplitude linearly, frequency in log); then, `rounds − 1` more
    times, around the best point so far with half the span.
    """
    g = grid or DitherGrid.for_rig(rig)
    na, nf = len(g.amplitudes), len(g.frequencies_hz)
    total = (0 if coarse_pct is not None else na * nf) + (best_cells + rounds - 1) * points**2
    bar = tqdm(
        total=total * len(phases), desc=f"tune dither {rig.name}", disable=not progress, leave=False
    )
    if coarse_pct is None:
        A, F = np.meshgrid(g.amplitudes, g.frequencies_hz, indexing="ij")
        errs = evaluate_dithers(
            rig, A.ravel(), F.ravel(), phases, compensator=compensator, progress=bar.update
        )
        coarse_pct = errs.mean(axis=1).reshape(na, nf)
    da = float(g.amplitudes[1] - g.amplitudes[0]) if na > 1 else 0.1 * rig.breakaway
    dlf = float(np.log(g.frequencies_hz[1] / g.frequencies_hz[0])) if nf > 1 else 0.1
    a_hi = rig.amplifier.torque_limit
    f_lo, f_hi = float(g.frequencies_hz[0]), float(g.frequencies_hz[-1])
    order = np.argsort(coarse_pct, axis=None)[:best_cells]
    centres = [
        (float(g.amplitudes[i]), float(g.frequencies_hz[j]))
        for i, j in zip(*np.unravel_index(order, coarse_pct.shape), strict=True)
    ]
    refined: list[DitherScore] = []
    span_a, span_lf = da, dlf
    for round_ in range(rounds):
        a_pts: list[float] = []
        f_pts: list[float] = []
        for a0, f0 in centres:
            for a in np.linspace(a0 - span_a, a0 + span_a, points):
                for lf in np.linspace(math.log(f0) - span_lf, math.log(f0) + span_lf, points):
                    a_pts.append(float(np.clip(a, 0.0, a_hi)))
                    f_pts.append(float(np.clip(math.exp(lf), f_lo, f_hi)))
        errs = evaluate_dithers(
            rig,
            np.array(a_pts),
            np.array(f_pts),
            phases,
            compensator=compensator,
            progress=bar.update,
        )
        refined += [
            DitherScore(a, f, float(e.mean()), float(e.max()))
            for a, f, e in zip(a_pts, f_pts, errs, strict=True)
        ]
        if round_ < rounds - 1:
            best = min(refined, key=lambda s: s.error_pct)
            centres = [(best.amplitude, best.frequency_hz)]
            span_a, span_lf = span_a / 2.0, span_lf / 2.0
    bar.close()
    i, j = np.unravel_index(int(np.argmin(coarse_pct)), coarse_pct.shape)
    coarse_best = DitherScore(
        float(g.amplitudes[i]), float(g.frequencies_hz[j]), float(coarse_pct[i, j]), math.nan
    )
    choice = min([*refined, coarse_best], key=lambda s: s.error_pct)
    return DitherTuning(g, coarse_pct, refined, choice)


class HeldOut(NamedTuple):
    """A dither judged on phases the tuner never used."""

    amplitude: float  # [N·m]
    frequency_hz: float  # [Hz]
    median_pct: float  # [%]
    mean_pct: float  # [%]
    worst_pct: float  # [%]


def held_out(
    rig: Rig,
    settings: list[tuple[float, float]],
    *,
    compensator: ModelCompensator | None = None,
    phases: tuple[float, ...] = HELD_OUT_PHASES,
) -> list[HeldOut]:
    """Each (amplitude, frequency) setting's errors over the held-out phases."""
    a = np.array([s[0] for s in settings])
    f = np.array([s[1] for s in settings])
    errs = evaluate_dithers(rig, a, f, phases, compensator=compensator)
    return [
        HeldOut(float(ai), float(fi), float(np.median(e)), float(e.mean()), float(e.max()))
        for ai, fi, e in zip(a, f, errs, strict=True)
    ]
