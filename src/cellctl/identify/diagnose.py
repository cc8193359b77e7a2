"""The discrepancy workflow: find where the model and the measurements part, name what is missing.

1. Velocity and acceleration from the quantized positions (Savitzky–Golay, see derivatives.md).
2. Each run is cut into blocks that take turns: fit, fit, select, test. Parameters are fitted on
   the fit blocks only, moves are chosen on the select blocks, and the gaps the report gives are
   measured on the test blocks, which neither saw. (Steps 1 and 2: prepared.py.)
3. The gap: multiple shooting over short windows from the measured state (shooting.py), so that
   closed-loop inputs and stick-slip are simulated honestly.
4. Moves: add a library kind, replace a kind by another of its family, reshape a kind, re-fit
   the given parameters, or re-fit the gain. Each is fitted (fit.py), scored by its gap on the
   select blocks, and the best is kept when it shrinks the gap by at least MIN_IMPROVEMENT; among
   moves within PARSIMONY of the best, the one adding fewest parameters wins.
5. What changed is named: added kinds with all their parameters, given kinds or the inertia or
   gain whose parameters moved by more than SIGNIFICANT (relative); smaller changes are reverted.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from cellctl.effects import AxisModel, Coulomb, Effect
from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.identify.candidates import SPECS, FitData, ForceSpec, InputSpec
from cellctl.identify.fit import Move, fit, model_actuator_torque
from cellctl.identify.localize import Disagreement, locate
from cellctl.identify.polish import polish
from cellctl.identify.prepared import (
    DiagnoseOptions,
    Prepared,
    RunsTooShortError,
    prepare,
)
from cellctl.identify.runaway import refuse_runaway
from cellctl.identify.runs import Run
from cellctl.identify.shooting import gap

__all__ = [
    "EXPLAINED_GAP",
    "MIN_IMPROVEMENT",
    "PARSIMONY",
    "SIGNIFICANT",
    "DiagnoseOptions",
    "Diagnosis",
    "Prepared",
    "RunsTooShortError",
    "diagnose",
    "equation_residual",
    "prepare",
    "refuse_runaway",
]

MIN_IMPROVEMENT = 0.10  # [-] a move must shrink the select-block gap by this share
GAP_RESOLUTION = 0.01  # [-] ... and by this much: finer gains are at the data's resolution
PARSIMONY = 0.03  # [-] moves this close to the best (penalized) gap count as equally good
BREAKAWAY_MARGIN_UNFORCED = 0.03  # [-] a free decay's breakaway from stuck samples must predict
# this much better than fs = fc (its stuck samples are mostly slow swings' turning points)
PENALTY = 0.03  # [-] relative gap each fitted number a move adds must buy
SIGNIFICANT = 0.10  # [-] relative change that makes a re-fitted parameter "corrected"
EXPLAINED_GAP = 0.25  # [-] "explains the data" needs a gap below this with nothing named;
# correct models of the synthetic cases score 0.002–0.022, EMPS's corrected model 0.065
ANGLES = {"q0"}  # parameters that are angles: gravity's equilibrium
ANGLE_SCALE = 1.0  # [rad] an angle's change, wrapped to (−π, π], is judged against this, not
# against the kind's largest parameter (mgl, in N·m): a shift Δq0 changes mgl·sin(q − q0) by up
# to mgl·|Δq0|, so 0.1 rad is the 10 % SIGNIFICANT of the term, whatever q0 is
SMALL_SHARE = 0.05  # [-] a parameter near 0 is judged against this share of its kind's largest
MIN_FIT_SAMPLES = 100  # moving samples the fit blocks must hold: a dozen parameters are fitted
POLISHED = 3  # moves polished per round, best fast gaps first
FINALIST_RANGE = 3.0  # ... among those within this factor of the best fast gap
REFIT = Move("refit the given parameters")  # the move every round offers: the given kinds


@dataclass(frozen=True)
class Diagnosis:
    """What the workflow found; `report()` is the contract's JSON."""

    given: AxisModel
    corrected: AxisModel
    named: list[dict[str, Any]]
    dropped: list[str]
    gap_before: float
    gap_after: float
    disagreement: list[Disagreement]
    history: list[dict[str, Any]]
    metric: str

    def report(self) -> dict[str, Any]:
        return {
            "named": self.named,
            "dropped": self.dropped,
            "gap_before": self.gap_before,
            "gap_after": self.gap_after,
            "metric": self.metric,
            "disagreement": [d.to_dict() for d in self.disagreement],
            "verdict": self.verdict(),
            "moves": self.history,
        }

    def verdict(self) -> str:
        """One line: what was named, or that nothing had to be, or that nothing could be."""
        if self.named:
            return "named: " + ", ".join(n["kind"] for n in self.named)
        if self.gap_after >= EXPLAINED_GAP:
            return (
                f"nothing named, but the model does not explain the data: its gap is "
                f"{self.gap_after:.3g} (1: no better than keep going), and no move of the "
                "library shrinks it"
            )
        # "Nothing missing" is relative to the runs: an effect they barely excite (a quadratic
        # drag in one slow free decay: 5 % of gap, where a move must buy 10 %) is not resolved,
        # so the verdict says what it can vouch for, with the gap to judge it by.
        resolved = f"nothing these runs resolve is missing (gap {self.gap_after:.3g})"
        if self.dropped:  # a term the data did not need, and nothing missing
            return f"the model explains the data without {', '.join(self.dropped)}: {resolved}"
        return f"the model explains the data: {resolved}"


def _with_breakaway(model: AxisModel, stuck: FitData) -> AxisModel:
    """Coulomb's breakaway from the stuck samples: the largest net torque the axis withstood."""
    if len(stuck.q) < 20:
        return model
    effects: list[Effect] = []
    net = np.abs(
        model_actuator_torque(model, stuck) - np.asarray(model.conservative_torque(stuck.q))
    )
    withstood = float(np.percentile(net, 99.5))
    for e in model.effects:
        stiffer = isinstance(e, Coulomb) and withstood > e.fc
        effects.append(Coulomb(fc=e.fc, fs=withstood) if stiffer else e)  # type: ignore[attr-defined]
    return model.with_effects(effects)


def _penalized(gap_value: float, move: Move) -> float:
    """The gap with the complexity cost: each fitted number the move adds must earn PENALTY."""
    return gap_value * (1.0 + PENALTY * max(move.extra_parameters(), 0))


def _moves(model: AxisModel, *, unforced: bool = False) -> list[Move]:
    """Every move from `model`; on runs without input (`unforced`: a free decay) none that
    acts through the input (the gain, delay, deadzone, saturation), which such runs cannot see."""
    kinds = set(model.kinds)
    moves = [REFIT] if unforced else [REFIT, Move("refit the gain", free_gain=True)]
    for kind, spec in SPECS.items():
        if unforced and isinstance(spec, InputSpec):
            continue
        family_present = [
            k for k in kinds if k in SPECS and SPECS[k].family == spec.family and k != kind
        ]
        if kind not in kinds and not (spec.family == "coulomb" and family_present):
            moves.append(Move(f"add {kind}", add=kind))
        for other in family_present:
            moves.append(Move(f"replace {other} by {kind}", add=kind, drop=other))
    for kind in kinds:
        if kind in SPECS and SPECS[kind].shape_names:
            moves.append(Move(f"reshape {kind}", reshape=kind))
    return moves


def _eliminate(model: AxisModel, gap_now: float, score: Any) -> tuple[AxisModel, float]:
    """Backward elimination: drop every force effect the model predicts as well without."""
    improved = True
    while improved:
        improved = False
        for e in model.effects:
            if not isinstance(SPECS.get(e.kind), ForceSpec):
                continue
            without = model.without(e.kind)
            g = score(without)
            if g <= gap_now * (1 + PARSIMONY):
                model, gap_now, improved = without, min(g, gap_now), True
                break
    return model, gap_now


def _as_gain_change(given: AxisModel, final: AxisModel, score: Any) -> AxisModel:
    """A re-fit that scaled the inertia and every force term alike is a gain change: say so.

    Input and position alone fix only the ratios gain : inertia : force terms; among equal
    explanations the report names the one with fewest changes.
    """
    if final.gain != given.gain or final.kinds != given.kinds:
        return final
    k = final.inertia / given.inertia
    equivalent = given.replace(gain=given.gain / k)
    if score(equivalent) <= score(final) * (1 + PARSIMONY):
        return equivalent
    return final


def _relative_change(new: float, old: float, scale: float) -> float:
    return abs(new - old) / max(abs(old), scale, 1e-300)


def _wrapped(angle: float) -> float:
    """`angle` [rad] wrapped to (−π, π]."""
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


def _changed_significantly(new: dict[str, float], old: dict[str, float]) -> bool:
    """Whether any of an effect's parameters moved by more than SIGNIFICANT.

    An angle's change is the physical one, wrapped (a fitted q0 lies in (−π, π], so 3.10 and
    −3.10 rad are 0.08 rad apart, not 6.2), against ANGLE_SCALE. Any other parameter's is
    relative, with a floor of SMALL_SHARE of the kind's largest non-angle parameter for those
    near 0; an angle is in other units and stays out of that scale.
    """
    scale = max((abs(x) for k, x in old.items() if k not in ANGLES), default=0.0)
    for k, before in old.items():
        if k in ANGLES:
            change = abs(_wrapped(new[k] - before)) / ANGLE_SCALE
        else:
            change = _relative_change(new[k], before, SMALL_SHARE * scale)
        if change > SIGNIFICANT:
            return True
    return False


def _name_changes(
    given: AxisModel, final: AxisModel
) -> tuple[AxisModel, list[dict[str, Any]], list[str]]:
    """Named changes, with insignificant re-fits reverted to the given values."""
    named: list[dict[str, Any]] = []
    inertia, gain = given.inertia, given.gain
    if _relative_change(final.inertia, given.inertia, 0.0) > SIGNIFICANT:
        inertia = final.inertia
        named.append({"kind": "inertia", "params": {"value": inertia}})
    if _relative_change(final.gain, given.gain, 0.0) > SIGNIFICANT:
        gain = final.gain
        named.append({"kind": "gain", "params": {"value": gain}})
    old = {e.kind: e for e in given.effects}
    effects: list[Effect] = []
    for e in final.effects:
        before = old.get(e.kind)
        if before is None:
            named.append({"kind": e.kind, "params": e.params()})
            effects.append(e)
            continue
        if _changed_significantly(e.params(), before.params()):
            named.append({"kind": e.kind, "params": e.params()})
            effects.append(e)
        else:
            effects.append(before)
    dropped = [e.kind for e in given.effects if e.kind not in {x.kind for x in final.effects}]
    return given.replace(inertia=inertia, gain=gain, effects=tuple(effects)), named, dropped


def equation_residual(model: AxisModel, data: FitData) -> Array:
    """τ_act − inertia·a − Σ force terms over the samples [N·m] or [N]."""
    tau = model_actuator_torque(model, data)
    return np.asarray(tau - model.inertia * data.a - np.asarray(model.force_torque(data.q, data.v)))


def _with_and_without_breakaway(
    fitted: AxisModel,
    stuck: FitData,
    select_gap: Callable[[AxisModel], float],
    move: Move,
    unforced: bool,
) -> list[tuple[float, Move, AxisModel]]:
    """A move's fitted model scored as fitted (fs = fc) and with the level the stuck samples
    withstood as its breakaway, which the equation error cannot see (it lives at rest). Both go
    on to the ranking and the polish, where the breakaway of forced runs — the axis held by its
    friction against the input — shows (the CRS waist's fs = 0.60). Without input (a free decay)
    the stuck samples are mostly the turning points of slow swings, where the encoder stands
    still for a while under a large torque: there the breakaway replaces fs = fc only if it
    predicts better by BREAKAWAY_MARGIN_UNFORCED (unchecked, fs came out 3.4× the truth)."""
    stiffer = _with_breakaway(fitted, stuck)
    g_fitted = select_gap(fitted)
    if stiffer == fitted:
        return [(g_fitted, move, fitted)]
    g_stiffer = select_gap(stiffer)
    if not unforced:
        return [(g_fitted, move, fitted), (g_stiffer, move, stiffer)]
    better = g_stiffer < (1.0 - BREAKAWAY_MARGIN_UNFORCED) * g_fitted
    return [(g_stiffer, move, stiffer) if better else (g_fitted, move, fitted)]


def diagnose(
    model: AxisModel, runs: Sequence[Run], options: DiagnoseOptions | None = None
) -> Diagnosis:
    opts = options or DiagnoseOptions()
    for run in runs:
        refuse_runaway(run)
    shortest = min(runs, key=lambda r: float(r.t[-1] - r.t[0]))
    seconds = float(shortest.t[-1] - shortest.t[0])
    if model.delay_seconds >= seconds / 2:  # the input would be held at its first value
        raise ConfigError(
            f"model {model.name}: its input delay ({model.delay_seconds:g} s) is half of run "
            f"{shortest.name} ({seconds:g} s) or more: is it in seconds?"
        )
    prep = prepare(runs, opts)
    train, stuck = prep.fit_data(model, 0)
    if len(train.q) < MIN_FIT_SAMPLES:
        names = ", ".join(r.name for r in runs)
        raise RunsTooShortError(
            f"runs {names}: {len(train.q)} samples of motion in the fit blocks, fewer than "
            f"{MIN_FIT_SAMPLES}: the axis must move in several {opts.block_s:g} s blocks of each "
            "run",
            shorter=("block_s",),
        )
    all_moving = [prep.fit_data(model, role)[0] for role in (0, 1, 2)]
    # A free decay: the input never acts. Decided here once, over every sample of every run, and
    # passed to the fit and the polish, which see only some blocks or windows: decided there
    # too, they could disagree on mixed runs (gain moves offered while the polish held the head).
    unforced = not any(np.any(run.u) for run in runs)

    def select_gap(m: AxisModel) -> float:
        return gap(m, prep.windows(1, m.delay_seconds))

    def test_gap(m: AxisModel) -> float:
        return gap(m, prep.windows(2, m.delay_seconds))

    current = model
    current_gap = select_gap(current)
    if not np.isfinite(current_gap):
        raise ConfigError(
            f"model {model.name}: its simulation diverges on the runs (inertia {model.inertia:g}, "
            f"gain {model.gain:g}): check their values and units"
        )
    history: list[dict[str, Any]] = []
    for _ in range(opts.max_moves):
        scored = []
        moves = _moves(current, unforced=unforced)
        for move in tqdm(moves, desc="candidate moves", disable=not opts.progress, leave=False):
            fitted = fit(current, train, move, unforced=unforced).model
            scored += _with_and_without_breakaway(fitted, stuck, select_gap, move, unforced)
        # The fast fits rank the moves; the best few are polished by simulation error (their
        # equation-error biases differ) before the choice is made.
        scored.sort(key=lambda s: _penalized(s[0], s[1]))
        finalists = []
        for g_fast, proposed, fitted in scored[:POLISHED]:
            if _penalized(g_fast, proposed) > FINALIST_RANGE * _penalized(
                scored[0][0], scored[0][1]
            ):
                break
            move = proposed
            touched = move.add or move.reshape
            candidate = polish(
                fitted,
                lambda d: prep.windows(0, d),
                free_gain=move.free_gain,
                touched=touched,
                unforced=unforced,
            )
            g = select_gap(candidate)
            if move.add is not None and move.drop is None:
                # The addition must earn its place itself, not through the re-fit it came with.
                # Without it, what is left is the re-fit: a finalist in its own right.
                reduced = candidate.without(move.add)
                g_without = select_gap(reduced)
                if not g < (1.0 - MIN_IMPROVEMENT) * g_without:
                    move, candidate, g = REFIT, reduced, g_without
            finalists.append((g, move, candidate))
        if not finalists:
            history.append(
                {"move": scored[0][1].name, "gap_select": scored[0][0], "accepted": False}
            )
            break
        best = min(_penalized(f[0], f[1]) for f in finalists)
        close = [f for f in finalists if _penalized(f[0], f[1]) <= best * (1 + PARSIMONY) + 1e-12]
        g, move, candidate = min(
            close,
            key=lambda f: (f[1].extra_parameters(), len(_name_changes(current, f[2])[1]), f[0]),
        )
        history.append({"move": move.name, "gap_select": g, "gap_select_before": current_gap})
        if not (g < (1.0 - MIN_IMPROVEMENT) * current_gap and current_gap - g > GAP_RESOLUTION):
            history[-1]["accepted"] = False
            break
        history[-1]["accepted"] = True
        current, current_gap = _eliminate(candidate, g, select_gap)
    current = _as_gain_change(model, current, select_gap)
    corrected, named, dropped = _name_changes(model, current)
    # Reverting the insignificant re-fits can leave a term with nothing to do: eliminate again.
    pruned, _ = _eliminate(corrected, select_gap(corrected), select_gap)
    if pruned != corrected:
        corrected, named, dropped = _name_changes(model, pruned)
    moving = FitData(
        q=np.concatenate([d.q for d in all_moving]),
        v=np.concatenate([d.v for d in all_moving]),
        a=np.concatenate([d.a for d in all_moving]),
        u=np.concatenate([d.u for d in all_moving]),
        t=np.concatenate([d.t for d in all_moving]),
        run=np.concatenate([d.run for d in all_moving]),
        dt=prep.dt,
        gain=model.gain,
    )
    residual = equation_residual(model, moving)
    where = locate(
        residual,
        {
            "time": moving.t,
            "position": moving.q,
            "velocity": moving.v,
            "acceleration": moving.a,
            "input": moving.u,
        },
    )
    return Diagnosis(
        given=model,
        corrected=corrected,
        named=named,
        dropped=dropped,
        gap_before=test_gap(model),
        gap_after=test_gap(corrected),
        disagreement=where,
        history=history,
        metric=(
            f"RMS position error of {opts.window_s:g} s multiple-shooting windows started from the "
            "measured state, divided by that of a constant-velocity prediction; on the test blocks "
            f"(one in four {opts.block_s:g} s blocks of each run, by a seeded shuffle), "
            "used neither to fit nor to select"
        ),
    )
