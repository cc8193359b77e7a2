"""The juggler report's friction identification (seed 000, §4.2 and Appendix E), from the runs
of `cellctl.identify.experiments.step_sweep`: the steady-state velocity of each held level (the
mean velocity over the last part of the hold), then Coulomb and viscous terms (optionally a
power-law exponent) fitted per direction to torque against velocity.

Units: velocities in [rad/s] or [m/s], levels in the rig's input unit, torques in [N·m] or [N]
(gain · level).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize

from cellctl.effects import CoulombAsymmetric, Effect, Viscous, ViscousPower
from cellctl.geometry import Array
from cellctl.identify.derivatives import quantum
from cellctl.identify.rig import ExperimentError
from cellctl.identify.runs import Run

STEADY_TAIL_S = 0.5  # [s] the steady-state velocity is the mean over this last part of a hold
MIN_CURVE_POINTS = 4  # steady-state points per direction a friction-curve fit needs
SETTLED_TOLERANCE = 0.01  # [1] a tail's two halves whose mean velocities differ more: unsettled
V_MIN = 0.1  # [unit/s] friction-curve points slower than this are at rest (the report's min_ssw)
DELTA_BOUNDS = (0.2, 4.0)  # [1] range of a fitted power-law exponent


class SteadyState(NamedTuple):
    """The friction-ID curve: one point per step run, sorted by level."""

    levels: Array  # (K,) held input, the rig's unit
    velocities: Array  # (K,) [unit/s] mean velocity over the last tail_s of each hold


def steady_state_curve(runs: Sequence[Run], *, tail_s: float = STEADY_TAIL_S) -> SteadyState:
    """Held level and steady-state velocity of each step run.

    The velocity is the mean of the backward difference over the last tail_s [s], i.e.
    (q[-1] − q[-1 − m])/(m·dt) with m = tail_s/dt: the juggler's "average of the last 100
    samples" (0.1 s at 1 kHz), longer by default because the mean of a quantized position's
    difference resolves one count per tail. The tail must lie inside the held level, and the
    velocity must have settled there: a run whose two tail halves' mean velocities differ by
    more than two encoder counts per half plus SETTLED_TOLERANCE of the speed is refused, with
    every such level named (a frictionless axis, or a hold short against the time constant
    J/b, had printed a "steady" velocity and a friction fit to it).
    """
    levels, velocities, unsettled = [], [], []
    for run in runs:
        m = round(tail_s / run.dt)
        if not 2 <= m < len(run):
            raise ExperimentError(
                f"run {run.name}: tail_s = {tail_s} s is {m} samples of {len(run)}"
            )
        tail = run.u[-1 - m :]
        if np.ptp(tail) > 1e-12 * max(1.0, float(np.max(np.abs(tail)))):
            raise ExperimentError(
                f"run {run.name}: the input changes within the last {tail_s} s, the tail the "
                "steady velocity is measured over (--tail); the level must be held longer "
                "than that (--hold)"
            )
        levels.append(float(run.u[-1]))
        velocities.append(float((run.q[-1] - run.q[-1 - m]) / (m * run.dt)))
        drift = _tail_drift(run, m)
        if drift is not None:
            unsettled.append(
                f"level {levels[-1]:+.4g} ({run.name}) {velocities[-1]:+.4g}, change {drift:+.3g}"
            )
    if unsettled:
        raise ExperimentError(
            f"the velocity has not settled at {len(unsettled)} of {len(runs)} levels (its mean "
            f"over the last {tail_s:g} s (--tail), and how much the tail's second half is "
            f"faster than its first, per s): {'; '.join(unsettled)}. A steady-state curve "
            "needs a steady velocity: hold each level longer (--hold), or leave out levels "
            "that never settle (an axis with too little friction to hold a speed, or under "
            "gravity, has none)"
        )
    order = np.argsort(levels, kind="stable")
    return SteadyState(np.asarray(levels)[order], np.asarray(velocities)[order])


def _tail_drift(run: Run, m: int) -> float | None:
    """The change [unit/s] of the mean velocity from the first half of the last m samples to the
    second, when it exceeds what the encoder resolves plus SETTLED_TOLERANCE of the speed;
    None for a settled tail. Each half's mean velocity is off by less than one count over its
    duration (the difference of two floored readings), so the halves differ by less than two
    counts when the axis is settled."""
    half = m // 2
    q, span = run.q, half * run.dt
    later = (q[-1] - q[-1 - half]) / span
    earlier = (q[-1 - half] - q[-1 - 2 * half]) / span
    drift = float(later - earlier)
    resolved = 2.0 * quantum(q) / span
    if abs(drift) <= resolved + SETTLED_TOLERANCE * abs(0.5 * (later + earlier)):
        return None
    return drift


class DirectionFit(NamedTuple):
    """Friction in one direction of motion, from the steady-state points of that direction."""

    coulomb: float  # [N·m] or [N], magnitude; a linear fit's intercept may come out < 0
    viscous: float  # [N·m/(unit/s)^delta], ≥ 0
    delta: float  # [1] exponent of |v| (1: linear viscous)
    points: int  # steady-state points used
    rms: float  # [N·m] or [N] RMS torque residual of the fit


class FrictionCurveFit(NamedTuple):
    """Per-direction friction from a friction-ID curve (the juggler's Table 3)."""

    positive: DirectionFit
    negative: DirectionFit

    def effects(self) -> tuple[Effect, Effect]:
        """coulomb_asymmetric and viscous (or viscous_power, one exponent) for a model file.

        The viscous kinds are symmetric, so the two directions' coefficients are averaged, as
        the report averaged its Table 3.
        """
        p, n = self.positive, self.negative
        if p.coulomb < 0.0 or n.coulomb < 0.0:
            raise ExperimentError(
                f"the fitted Coulomb levels are {p.coulomb:.4g} (+) and {n.coulomb:.4g} (−): a "
                "negative intercept says the curve is not a straight line; fit with power=True"
            )
        b = 0.5 * (p.viscous + n.viscous)
        velocity: Effect = Viscous(b=b) if p.delta == 1.0 else ViscousPower(b=b, delta=p.delta)
        return CoulombAsymmetric(fc_pos=p.coulomb, fc_neg=n.coulomb), velocity


def fit_friction_curve(
    levels: ArrayLike,
    velocities: ArrayLike,
    gain: float,
    *,
    v_min: float = V_MIN,
    v_max: float = math.inf,
    power: bool = False,
) -> FrictionCurveFit:
    """Coulomb and viscous friction per direction from steady-state points.

    At steady state the torque gain·level balances friction: |τ| = fc + b·|v|^delta for the
    points moving in the level's direction with v_min < |v| < v_max (the report fitted only
    the sloped segments: 0.1 to 12 rad/s, clear of rest and of saturation). power=False fits
    delta = 1 by linear least squares, as the report did, and keeps its intercept as it comes:
    on a curved friction-ID plot it can be negative, the report's own symptom ("the best fit
    line placed the Coulomb friction at a negative value"). power=True also fits one exponent
    shared by both directions (viscous_power has one), by nonlinear least squares with fc,
    b ≥ 0. Each direction needs MIN_CURVE_POINTS points, twice its unknowns, so that the RMS
    tests the curve rather than an exact solve; a linear slope b < 0 (torque falling with
    speed: no friction curve, e.g. levels under gravity) is refused.
    """
    u, v = np.asarray(levels, dtype=np.float64), np.asarray(velocities, dtype=np.float64)
    if u.shape != v.shape or u.ndim != 1:
        raise ExperimentError(f"levels {u.shape} and velocities {v.shape} must be equal 1-D")
    tau = gain * u
    picks = []
    for d, label in ((1.0, "positive"), (-1.0, "negative")):
        m = (np.sign(v) == d) & (np.sign(tau) == d) & (d * v > v_min) & (d * v < v_max)
        if int(m.sum()) < MIN_CURVE_POINTS:
            raise ExperimentError(
                f"fit_friction_curve: {int(m.sum())} {label} points with {v_min} < |v| < "
                f"{v_max}; need at least {MIN_CURVE_POINTS} (twice the Coulomb and viscous "
                "unknowns of a direction: fewer would be solved exactly, whatever the curve)"
            )
        picks.append((np.abs(v[m]), np.abs(tau[m])))

    def line(s: Array, t: Array) -> tuple[float, float]:
        coefs, *_ = np.linalg.lstsq(np.column_stack([np.ones_like(s), s]), t, rcond=None)
        return float(coefs[0]), float(coefs[1])

    starts = [line(s, t) for s, t in picks]
    if not power:
        sides = zip(("+", "−"), starts, strict=True)
        falling = [f"{label} {b:.4g}" for label, (_, b) in sides if b < 0.0]
        if falling:
            raise ExperimentError(
                f"fit_friction_curve: the torque falls as the speed rises (viscous slope "
                f"{', '.join(falling)}): these points are not a steady-state friction curve"
            )
        fits = [(fc, b, 1.0) for fc, b in starts]
    else:
        v_ref = float(np.median(np.concatenate([s for s, _ in picks])))  # conditions b

        def residual(x: Array) -> Array:
            delta = x[4]
            return np.concatenate(
                [
                    x[2 * i] + x[2 * i + 1] * (s / v_ref) ** delta - t
                    for i, (s, t) in enumerate(picks)
                ]
            )

        x0 = [max(starts[0][0], 0.0), max(starts[0][1] * v_ref, 1e-9)]
        x0 += [max(starts[1][0], 0.0), max(starts[1][1] * v_ref, 1e-9), 1.0]
        lo, hi = [0.0, 0.0, 0.0, 0.0, DELTA_BOUNDS[0]], [np.inf] * 4 + [DELTA_BOUNDS[1]]
        sol = optimize.least_squares(residual, x0, bounds=(lo, hi), method="trf", x_scale="jac")
        d = float(sol.x[4])
        fits = [(float(sol.x[2 * i]), float(sol.x[2 * i + 1]) / v_ref**d, d) for i in (0, 1)]
    out = []
    for (fc, b, d), (s, t) in zip(fits, picks, strict=True):
        rms = float(np.sqrt(np.mean((fc + b * s**d - t) ** 2)))
        out.append(DirectionFit(fc, b, d, int(s.size), rms))
    return FrictionCurveFit(out[0], out[1])
