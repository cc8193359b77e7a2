"""Fitting one model structure to the data by equation error.

For fixed shape parameters the axis equation, solved for the measured acceleration,

    a = (τ_act(u) − Σ_k columns_k·coefs_k) / inertia,

is linear in 1/inertia and coefs/inertia: least squares. The residual is in the units of the
acceleration, which no shape parameter changes — so shapes can be compared by it (in torque
units, a deadzone wide enough to null the input would "fit" perfectly with a zero inertia).
Over the shape parameters of the one kind being proposed (or reshaped), a grid search then a
Nelder–Mead refinement minimise that residual; the given model's other shapes stay fixed.

The "gain" hypothesis instead holds the inertia and frees the gain: the two scale together and
cannot both be identified from input and position alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize

from cellctl.effects import AxisModel, Effect, Role
from cellctl.geometry import Array
from cellctl.identify.candidates import SPECS, FitData, ForceSpec, InputSpec, KindSpec, Shape
from cellctl.identify.shooting import delayed

SEARCH_SAMPLES = 20_000  # the shape search runs on a subsample; the final solve on every sample


@dataclass(frozen=True)
class Move:
    """One proposal: add a kind, replace one kind by another, reshape a kind, or refit."""

    name: str
    add: str | None = None  # kind to add (or the replacement)
    drop: str | None = None  # kind it replaces
    reshape: str | None = None  # existing kind whose shape is searched again
    free_gain: bool = False  # hold the inertia, fit the gain

    def extra_parameters(self) -> int:
        """Fitted numbers the move adds to the model (its complexity cost)."""
        added = SPECS[self.add].complexity if self.add else 0
        dropped = SPECS[self.drop].complexity if self.drop else 0
        return added - dropped


class Fitted(NamedTuple):
    model: AxisModel
    residual_rms: float  # equation error on the fitted samples [N·m] or [N]


def actuator_input(data: FitData, effects: list[Effect], gain: float) -> Array:
    """τ_act over the samples for the given input/actuator effects (delay, deadzone, saturation)."""
    u = data.u
    delay = sum(float(e.params()["seconds"]) for e in effects if e.kind == "delay")
    if delay:
        u = np.concatenate(
            [
                delayed(data.t[data.run == r], data.u[data.run == r], delay)
                for r in np.unique(data.run)
            ]
        )
    for e in effects:
        if e.kind == "deadzone":
            u = np.asarray(e.apply(u))  # type: ignore[attr-defined]
    tau = gain * u
    for e in effects:
        if e.kind == "torque_saturation":
            tau = np.asarray(e.limit(tau, data.v))  # type: ignore[attr-defined]
    return tau


def model_actuator_torque(model: AxisModel, data: FitData) -> Array:
    """τ_act over the samples with the model's own gain and input/actuator effects."""
    inputs = [e for e in model.effects if e.role is not Role.FORCE]
    return actuator_input(data, inputs, model.gain)


def _solve(
    model: AxisModel,
    data: FitData,
    effects: list[Effect],
    probe: tuple[KindSpec, Shape] | None,
    *,
    free_gain: bool,
    unforced: bool,
) -> tuple[Array, float, list[Effect]]:
    """Least squares for fixed shapes: (coefficients, residual RMS, effects rebuilt from them);
    `unforced` (runs without input, decided by the caller over all of them) holds the inertia."""
    inputs = [e for e in effects if isinstance(SPECS.get(e.kind), InputSpec)]
    forces = [e for e in effects if isinstance(SPECS.get(e.kind), ForceSpec)]
    if probe is not None and isinstance(probe[0], InputSpec):
        inputs = [e for e in inputs if e.kind != probe[0].kind] + [
            probe[0].effect(np.empty(0), probe[1])
        ]
    blocks: list[tuple[ForceSpec, Shape]] = []
    for e in forces:
        spec = SPECS[e.kind]
        assert isinstance(spec, ForceSpec)
        blocks.append((spec, spec.shape_of(e)))
    if probe is not None and isinstance(probe[0], ForceSpec):
        blocks = [b for b in blocks if b[0].kind != probe[0].kind] + [(probe[0], probe[1])]
    columns = [spec.columns(data, shape) for spec, shape in blocks]
    if unforced:  # runs without input (not a model whose deadzone nulls the input)
        return _solve_unforced(model, data, blocks, columns, free_gain=free_gain, inputs=inputs)
    tau = actuator_input(data, inputs, 1.0 if free_gain else model.gain)
    X = np.concatenate([tau[:, None]] + [-c for c in columns], axis=1)
    beta, *_ = np.linalg.lstsq(X, data.a, rcond=None)
    residual = float(np.sqrt(np.mean((X @ beta - data.a) ** 2)))
    if not beta[0] > 0.0:  # the input does not accelerate the axis: no physical fit
        return np.full(len(beta), np.nan), np.inf, list(effects)
    # a = β0·τ − Σ β_k·col_k: β0 = 1/inertia (or gain/inertia), β_k = coef_k/inertia.
    inertia = model.inertia if free_gain else 1.0 / beta[0]
    coefs = np.concatenate([[beta[0] * inertia if free_gain else inertia], beta[1:] * inertia])
    return coefs, residual, _rebuild(data, blocks, coefs) + inputs


def _solve_unforced(
    model: AxisModel,
    data: FitData,
    blocks: list[tuple[ForceSpec, Shape]],
    columns: list[Array],
    *,
    free_gain: bool,
    inputs: list[Effect],
) -> tuple[Array, float, list[Effect]]:
    """The solve of runs without input (a free decay): the inertia held at the model's.

    With τ_act ≡ 0 the equation inertia·a = −Σ terms fixes only the ratios coef/inertia; the
    model's inertia (like the gravity term the free-decay energy fit takes from the model) sets
    their scale. The gain, which nothing multiplies, stays as it is.
    """
    if not columns:  # nothing to fit: no input, no force term
        return np.full(1, np.nan), np.inf, list(inputs)
    X = -np.concatenate(columns, axis=1)
    beta, *_ = np.linalg.lstsq(X, data.a, rcond=None)
    residual = float(np.sqrt(np.mean((X @ beta - data.a) ** 2)))
    head = model.gain if free_gain else model.inertia
    coefs = np.concatenate([[head], beta * model.inertia])
    return coefs, residual, _rebuild(data, blocks, coefs) + inputs


def _rebuild(data: FitData, blocks: list[tuple[ForceSpec, Shape]], coefs: Array) -> list[Effect]:
    """The force effects from the solved coefficients (coefs[0] is the inertia or gain)."""
    rebuilt: list[Effect] = []
    at = 1
    for spec, shape in blocks:
        width = spec.columns(_one_sample(data), shape).shape[1]
        rebuilt.append(spec.effect(coefs[at : at + width], shape))
        at += width
    return rebuilt


def _one_sample(data: FitData) -> FitData:
    return FitData(
        data.q[:1], data.v[:1], data.a[:1], data.u[:1], data.t[:1], data.run[:1], data.dt, data.gain
    )


def _subsample(data: FitData, n: int, seed: int = 0) -> FitData:
    if len(data.q) <= n:
        return data
    idx = np.sort(np.random.default_rng(seed).choice(len(data.q), n, replace=False))
    return FitData(
        data.q[idx],
        data.v[idx],
        data.a[idx],
        data.u[idx],
        data.t[idx],
        data.run[idx],
        data.dt,
        data.gain,
    )


def _search_shape(
    model: AxisModel,
    data: FitData,
    effects: list[Effect],
    spec: KindSpec,
    *,
    free_gain: bool,
    unforced: bool,
) -> Shape:
    """The shape of `spec` minimising the equation error: grid, then Nelder–Mead."""
    small = _subsample(data, SEARCH_SAMPLES)
    # Delay needs whole runs to shift the input: search it on every sample.
    search = data if spec.kind == "delay" else small
    lows = np.array([b[0] for b in spec.shape_bounds])
    highs = np.array([b[1] for b in spec.shape_bounds])

    def cost(shape: Array) -> float:
        s = tuple(float(x) for x in np.clip(shape, lows, highs))
        return _solve(model, search, effects, (spec, s), free_gain=free_gain, unforced=unforced)[1]

    grid = spec.shape_grid(data)
    scores = [cost(np.array(s)) for s in grid]
    best = np.array(grid[int(np.argmin(scores))], dtype=float)
    if best.size:
        step = np.maximum(np.abs(best) * 0.2, 1e-3 * data.dt)
        simplex = np.vstack([best] + [best + np.diag(step)[i] for i in range(best.size)])
        with np.errstate(invalid="ignore"):  # a simplex of unfit shapes (cost inf) is no error
            res = minimize(
                cost,
                best,
                method="Nelder-Mead",
                options={"initial_simplex": simplex, "xatol": 1e-4, "fatol": 1e-9, "maxiter": 200},
            )
        if res.fun <= min(scores):
            best = np.clip(res.x, lows, highs)
    return tuple(float(x) for x in best)


def fit(model: AxisModel, data: FitData, move: Move, *, unforced: bool) -> Fitted:
    """The model after one move, every linear coefficient and the inertia (or gain) re-fitted.

    `unforced`: the runs have no input (a free decay), which the caller decides over all of them
    (`data` is one block of them, and its input may be zero where the runs' is not): the inertia
    is then held and the terms are fitted against it.
    """
    effects = [e for e in model.effects if e.kind != move.drop]
    probe: tuple[KindSpec, Shape] | None = None
    kind = move.add or move.reshape
    if kind is not None:
        spec = SPECS[kind]
        probe = (
            spec,
            _search_shape(model, data, effects, spec, free_gain=move.free_gain, unforced=unforced)
            if spec.shape_names
            else (),
        )
    coefs, residual, rebuilt = _solve(
        model, data, effects, probe, free_gain=move.free_gain, unforced=unforced
    )
    if not np.all(np.isfinite(coefs)):
        return Fitted(model, np.inf)  # the input explains no acceleration: not a candidate
    if move.free_gain:
        fitted = model.replace(gain=float(coefs[0]), effects=tuple(rebuilt))
    else:
        fitted = model.replace(inertia=float(coefs[0]), effects=tuple(rebuilt))
    return Fitted(fitted, residual)
