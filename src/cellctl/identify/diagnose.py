"""The discrepancy workflow: find where the model and the measurements part, name what is missing.

1. Velocity and acceleration from the quantized positions (Savitzky–Golay, see derivatives.md).
2. Each run is cut into blocks that take turns: fit, fit, select, test. Parameters are fitted on
   the fit blocks only, moves are chosen on the select blocks, and the gaps the report gives are
   measured on the test blocks, which neither saw.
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
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.signal import savgol_filter
from tqdm import tqdm

from cellctl.effects import AxisModel, Coulomb, Effect
from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.identify.candidates import SPECS, FitData, ForceSpec, InputSpec
from cellctl.identify.derivatives import savgol
from cellctl.identify.fit import Move, fit, model_actuator_torque
from cellctl.identify.localize import Disagreement, locate
from cellctl.identify.polish import polish
from cellctl.identify.runaway import refuse_runaway
from cellctl.identify.runs import Run
from cellctl.identify.shooting import Windows, delayed, gap

Mask = NDArray[np.bool_]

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
MAX_MOVES = 4
POLISHED = 3  # moves polished per round, best fast gaps first
FINALIST_RANGE = 3.0  # ... among those within this factor of the best fast gap
REFIT = Move("refit the given parameters")  # the move every round offers: the given kinds


class RunsTooShortError(ConfigError):
    """The runs hold too little for the diagnosis's blocks or windows.

    `problem` says what is missing and `shorter` which DiagnoseOptions fields, made shorter,
    would help; the message advises them by those names. A command words its own remedy with
    `with_remedy`, since only it knows its options (`model diagnose` has --block and --window,
    `bench diagnose` only --seconds).
    """

    def __init__(self, problem: str, shorter: tuple[str, ...]) -> None:
        self.problem = problem
        self.shorter = shorter
        super().__init__(f"{problem} (longer runs, or a shorter {' or '.join(shorter)})")

    def with_remedy(self, remedy: str) -> ConfigError:
        """The same problem with the caller's remedy in place of the options' names."""
        return ConfigError(f"{self.problem} ({remedy})")


@dataclass(frozen=True)
class DiagnoseOptions:
    window_s: float = 0.2  # [s] multiple-shooting window
    block_s: float = 1.0  # [s] fit/select/test blocks
    savgol_s: float = 0.031  # [s] Savitzky–Golay window for v and a
    savgol_order: int = 3
    max_moves: int = MAX_MOVES
    progress: bool = False

    def __post_init__(self) -> None:
        for name, flag in (
            ("window_s", " (--window)"),
            ("block_s", " (--block)"),
            ("savgol_s", ""),
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(
                    f"diagnosis option {name}{flag}: must be finite and > 0, got {value}"
                )


@dataclass
class Prepared:
    """Per-run arrays and the fit/select/test split."""

    runs: list[Run]
    q_smooth: list[Array]
    v: list[Array]
    a: list[Array]
    role: list[NDArray[np.int_]]  # per sample: 0 fit, 1 select, 2 test
    stuck: list[Mask]  # per sample: no encoder change across the derivative window
    blurred: list[Mask]  # per sample: the derivative window spans a rest or a reversal
    edge: list[Mask]  # per sample: too near a run's ends for the derivative window
    dt: float
    window: int  # samples per shooting window
    _window_cache: dict[tuple[int, float], Windows] = field(default_factory=dict)

    def windows(self, role: int, delay: float) -> Windows:
        key = (role, delay)
        if key not in self._window_cache:
            self._window_cache[key] = self._make_windows(role, delay)
        return self._window_cache[key]

    def _make_windows(self, role: int, delay: float) -> Windows:
        q0, v0, us, qs = [], [], [], []
        w = self.window
        for run, qsm, v, r, edge in zip(
            self.runs, self.q_smooth, self.v, self.role, self.edge, strict=True
        ):
            u = delayed(run.t - run.t[0], run.u, delay)
            for start in range(0, len(run) - w - 1, w):
                if r[start] != role or r[start + w] != role or edge[start] or edge[start + w]:
                    continue
                q0.append(qsm[start])
                v0.append(v[start])
                us.append(u[start : start + w])
                qs.append(run.q[start : start + w + 1])
        if not q0:
            names = ", ".join(r.name for r in self.runs)
            raise RunsTooShortError(
                f"runs {names}: no complete {self.window}-sample shooting window fits in a "
                f"{('fit', 'select', 'test')[role]} block; the runs are too short for the blocks "
                "(each run needs several blocks of each role)",
                shorter=("block_s", "window_s"),
            )
        return Windows(np.array(q0), np.array(v0), np.array(us), np.array(qs), self.dt)

    def fit_data(self, model: AxisModel, mask_role: int = 0) -> tuple[FitData, FitData]:
        """(moving samples of the given role, stuck samples of that role)."""

        def gather(pick: list[Mask]) -> FitData:
            runs = list(zip(self.runs, self.q_smooth, self.v, self.a, pick, strict=True))

            def cat(values: list[Array]) -> Array:
                return np.concatenate(values)

            return FitData(
                q=cat([qs[m] for _, qs, _, _, m in runs]),
                v=cat([v[m] for _, _, v, _, m in runs]),
                a=cat([a[m] for _, _, _, a, m in runs]),
                u=cat([r.u[m] for r, _, _, _, m in runs]),
                t=cat([(r.t - r.t[0])[m] for r, _, _, _, m in runs]),
                run=cat([np.full(int(m.sum()), i) for i, (_, _, _, _, m) in enumerate(runs)]),
                dt=self.dt,
                gain=model.gain,
            )

        moving = [
            (r == mask_role) & ~b & ~e
            for r, b, e in zip(self.role, self.blurred, self.edge, strict=True)
        ]
        resting = [
            (r == mask_role) & s & ~e
            for r, s, e in zip(self.role, self.stuck, self.edge, strict=True)
        ]
        return gather(moving), gather(resting)


def prepare(runs: Sequence[Run], options: DiagnoseOptions) -> Prepared:
    dt = runs[0].dt
    for run in runs:
        if abs(run.dt - dt) > 1e-3 * dt:
            raise ConfigError(
                f"run {run.name} is sampled at {1 / run.dt:.6g} Hz, the first at {1 / dt:.6g} Hz: "
                "diagnose runs of one rate together"
            )
    n_sg = max(round(options.savgol_s / dt) | 1, options.savgol_order + 2 | 1)
    window = round(options.window_s / dt)
    if window < 2:
        raise ConfigError(
            f"the shooting window ({options.window_s:g} s) is {window} sample(s) of "
            f"{dt:g} s: it needs at least 2 (is t in seconds?)"
        )
    for run in runs:
        if len(run) < 2 * n_sg:
            raise ConfigError(
                f"run {run.name}: {len(run)} samples; the derivatives' window alone is {n_sg}"
            )
    q_s: list[Array] = []
    vs: list[Array] = []
    as_: list[Array] = []
    roles: list[NDArray[np.int_]] = []
    stucks: list[Mask] = []
    blurs: list[Mask] = []
    edges: list[Mask] = []
    kernel = np.ones(n_sg)
    for run in runs:
        q_s.append(savgol_filter(run.q, n_sg, options.savgol_order, mode="interp"))
        # v and a by the documented method (derivatives.md): one Savitzky–Golay fit per sample.
        derived = savgol(run.q, dt, window_s=options.savgol_s, order=options.savgol_order)
        vs.append(np.asarray(derived.v))
        as_.append(np.asarray(derived.a))
        # Blocks take the roles fit, fit, select, test in a shuffled (seeded) order, so that a
        # periodic excitation cannot put all of one kind of motion in one role.
        block = np.floor((run.t - run.t[0]) / options.block_s).astype(int)
        pattern = np.tile([0, 0, 1, 2], block[-1] // 4 + 1)
        roles.append(np.random.default_rng(len(roles)).permutation(pattern)[block])
        change = np.abs(np.diff(run.q, prepend=run.q[0])) > 0
        moving = np.convolve(change.astype(float), kernel, mode="same") > 0
        stucks.append(~moving)
        # Within a window of a rest or a reversal the smoothed v and a blur what sgn(v) does
        # sharply; those samples would bias every friction fit, so the regression skips them.
        reversal = np.diff(np.sign(vs[-1]), prepend=np.sign(vs[-1][0])) != 0
        blurs.append(np.convolve((~moving | reversal).astype(float), kernel, mode="same") > 0)
        edge = np.zeros(len(run), dtype=bool)
        edge[: n_sg // 2 + 1] = edge[-(n_sg // 2 + 1) :] = True
        edges.append(edge)
    return Prepared(
        list(runs),
        q_s,
        vs,
        as_,
        roles,
        stucks,
        blurs,
        edges,
        dt,
        window,
    )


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
        if self.dropped:  # a term the data did not need, and nothing missing
            return f"the model explains the data without {', '.join(self.dropped)}"
        return "the model explains the data: nothing is missing"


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
