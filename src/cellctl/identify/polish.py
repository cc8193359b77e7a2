"""Simulation-error refinement of a chosen model: multiple-shooting nonlinear least squares.

The equation-error fits (fit.py) are fast but biased: the smoothed acceleration loses the peaks
of the motion, and the samples that reveal an input deadzone or a torque limit are the ones the
regression skips (around rests and reversals). Once a move is chosen, every parameter — the
inertia (or the gain, after a gain move) and each effect's — is refined against the positions
the model predicts over the fit blocks' shooting windows, which is what the gap measures.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from cellctl.effects import AxisModel, Effect
from cellctl.geometry import Array
from cellctl.identify.candidates import SPECS, InputSpec
from cellctl.identify.shooting import Windows, simulate

MAX_WINDOWS = 100  # windows used (evenly picked): enough to pin every parameter, fast to simulate
MAX_EVALUATIONS = 12  # per parameter (plus one): about a dozen Gauss–Newton steps


def _flatten(
    model: AxisModel, free_gain: bool, touched: str | None
) -> tuple[Array, list[tuple[int, str]]]:
    """The free parameters: inertia (or gain), every force coefficient, and all of `touched`.

    Shape parameters (exponents, vs, the breakaway fs, delays...) of the kinds the move did not
    touch stay as they are: data that cannot see them would let them drift.
    """
    values = [model.gain if free_gain else model.inertia]
    where: list[tuple[int, str]] = [(-1, "gain" if free_gain else "inertia")]
    for i, e in enumerate(model.effects):
        spec = SPECS.get(e.kind)
        fixed = set() if e.kind == touched or spec is None else {*spec.shape_names, "fs"}
        if isinstance(spec, InputSpec) and e.kind != touched:
            continue
        for name, value in e.params().items():
            if name in fixed:
                continue
            values.append(value)
            where.append((i, name))
    return np.array(values, dtype=float), where


def _build(model: AxisModel, x: Array, where: list[tuple[int, str]]) -> AxisModel | None:
    params: list[dict[str, float]] = [dict(e.params()) for e in model.effects]
    head = where[0][1]
    for value, (i, name) in zip(x[1:], where[1:], strict=True):
        params[i][name] = float(value)
    try:
        effects: list[Effect] = [type(e)(**p) for e, p in zip(model.effects, params, strict=True)]
        if head == "gain":
            return model.replace(gain=float(x[0]), effects=tuple(effects))
        return model.replace(inertia=float(x[0]), effects=tuple(effects))
    except Exception:  # a parameter left its valid range (a negative friction, say)
        return None


def _pick(windows: Windows, count: int) -> Windows:
    if windows.count <= count:
        return windows
    idx = np.linspace(0, windows.count - 1, count).astype(int)
    return Windows(windows.q0[idx], windows.v0[idx], windows.u[idx], windows.q[idx], windows.dt)


def polish(
    model: AxisModel,
    windows_for_delay: object,
    *,
    free_gain: bool = False,
    touched: str | None = None,
    unforced: bool,
) -> AxisModel:
    """`model` with every parameter refined on the fit blocks' windows.

    `windows_for_delay(seconds) -> Windows` gives the fit windows for a delay (the input shift
    is part of the model). `unforced`: the runs have no input (a free decay), as the caller
    decides over all of them, not over the windows picked here.
    """
    x_all, where = _flatten(model, free_gain, touched)
    delay_at = [
        k for k, (i, name) in enumerate(where) if i >= 0 and model.effects[i].kind == "delay"
    ]
    fixed = _pick(windows_for_delay(model.delay_seconds), MAX_WINDOWS)  # type: ignore[operator]
    # Without input (a free decay) the motion fixes only the ratios of the terms to the inertia,
    # and nothing multiplies the gain: the head is held, or the fit would drift along that ridge.
    free = np.ones(len(x_all), dtype=bool)
    free[0] = not unforced
    if not free.any():
        return model
    x0 = x_all[free]
    scale = np.where(np.abs(x0) > 0, np.abs(x0), 1.0)

    def full(z: Array) -> Array:
        x = x_all.copy()
        x[free] = z * scale
        return x

    def residual(z: Array) -> Array:
        x = full(z)
        candidate = _build(model, x, where)
        if candidate is None:
            return np.full(fixed.count * (fixed.q.shape[1] - 1), 1e3)
        w = _pick(windows_for_delay(candidate.delay_seconds), MAX_WINDOWS) if delay_at else fixed  # type: ignore[operator]
        err = simulate(candidate, w)[:, 1:] - w.q[:, 1:]
        return err.ravel()

    start = residual(np.ones_like(x0))
    if not np.all(np.isfinite(start)):
        return model
    result = least_squares(
        residual,
        np.ones_like(x0),
        method="trf",
        diff_step=1e-3,
        max_nfev=MAX_EVALUATIONS * (len(x0) + 1),
        x_scale=1.0,
    )
    if not result.success and result.cost >= 0.5 * float(start @ start):
        return model
    polished = _build(model, full(result.x), where)
    if polished is None or result.cost >= 0.5 * float(start @ start):
        return model
    return polished
