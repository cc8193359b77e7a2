"""The CRS waist paper's inertia–friction fit (seed 002), from the closed-loop sine runs of
`cellctl.identify.experiments.sine_excitation`: inertia, Coulomb and viscous friction fitted
together by nonlinear least squares against the torque the recorded command puts on the axis.

Units: q in [rad] or [m], torques in [N·m] or [N], inertia in [kg·m²] or [kg].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, signal

from cellctl.effects import AxisModel
from cellctl.geometry import Array
from cellctl.identify.derivatives import SAVGOL_WINDOW_S, savgol
from cellctl.identify.rig import ExperimentError
from cellctl.identify.runs import Run

PREFILTER_HZ = 20.0  # [Hz] common low-pass on q and u before the inertia–friction fit


class InertiaFrictionFit(NamedTuple):
    """Inertia and Coulomb–viscous friction fitted together (the CRS paper's equation 3)."""

    inertia: float  # [kg·m²] or [kg]
    fc_pos: float  # [N·m] or [N], Coulomb level moving in +q
    fc_neg: float  # [N·m] or [N], Coulomb magnitude moving in −q
    b: float  # [N·m·s/rad] or [N·s/m]
    rms: float  # [N·m] or [N] RMS torque residual over the samples used
    samples: int  # samples used (moving, clear of reversals and the run ends)


def _near(mask: NDArray[np.bool_], half: int) -> NDArray[np.bool_]:
    """Samples within ±half of a True in mask."""
    kernel = np.ones(2 * half + 1)
    return np.asarray(np.convolve(mask.astype(float), kernel, mode="same") > 0)


def _clear_of_reversals(v: Array, v_min: float, half: int, edge: int) -> NDArray[np.bool_]:
    """Samples whose whole ±half window moves one way faster than v_min (sgn(v) is sharp there,
    while the smoothed v and a blur it), and more than `edge` samples from either end."""
    flips = np.diff(np.sign(v), prepend=np.sign(v[0])) != 0
    keep = ~_near(np.asarray((np.abs(v) <= v_min) | flips, dtype=bool), half)
    edge = max(edge, half + 1)
    keep[:edge] = keep[-edge:] = False
    return keep


def _net_torque(run: Run, model: AxisModel | None, gain: float) -> tuple[Array, NDArray[np.bool_]]:
    """(τ, saturated) at the sample times: the torque the input puts on the axis less its
    conservative load, and where the actuator's limit binds.

    u[k] acts over [t_k, t_k + dt), so at t_k the torque is the mean of the two intervals
    around it. With a model: u through its deadzones and gain, delayed by its delay (zero
    before the run), then clipped by its torque_saturation at the sample's velocity, less its
    gravity; the model's inertia and friction are not used. With a bare gain: gain·u, nothing
    saturated.
    """
    if model is None:
        u_at = np.concatenate([run.u[:1], 0.5 * (run.u[1:] + run.u[:-1])])
        return gain * u_at, np.zeros(u_at.size, dtype=bool)
    pushed = gain * np.asarray(model.input_transform(run.u), dtype=np.float64)
    # Each interval's value at its middle; linear between middles is the two-interval mean.
    at = np.interp(run.t - model.delay_seconds, run.t + 0.5 * run.dt, pushed, left=0.0)
    reaching = at
    v = savgol(run.q, run.dt).v
    for sat in model.saturations:
        reaching = np.asarray(sat.limit(reaching, v), dtype=np.float64)
    saturated = np.abs(reaching) < np.abs(at) * (1.0 - 1e-9)
    load = np.asarray(model.conservative_torque(run.q), dtype=np.float64)
    return reaching - load, saturated


def fit_inertia_friction(
    runs: Sequence[Run],
    axis: AxisModel | float,
    *,
    v_min: float | None = None,
    cutoff_hz: float = PREFILTER_HZ,
    window_s: float = SAVGOL_WINDOW_S,
) -> InertiaFrictionFit:
    """Inertia, per-direction Coulomb and viscous friction from runs with known input gain.

    `axis` is what is known of the axis: a model, whose gain, input delay and deadzones,
    torque_saturation and gravity are taken as they are (its inertia and friction are what is
    fitted, and ignored), or a bare gain for an axis with none of those. Minimizes
    Σ (J·a + fc_pos·[v > 0] − fc_neg·[v < 0] + b·v − τ)² over the moving samples by
    `scipy.optimize.least_squares` (J > 0, fc, b ≥ 0), τ the torque that reaches the axis less
    its gravity (`_net_torque`): a fit to gain·u alone had put the actuator's clipping and the
    load into J and the friction (+121 % J on the juggler's saturated tilt axis, −72 % J on a
    pendulum). q and τ first pass through the same zero-phase low-pass (Butterworth, order 2,
    cutoff_hz), so that both sides of the equation see one filter: a closed loop on a
    quantized encoder puts count-sized jitter into u that a derivative filter on q alone would
    weigh differently (measured: J 6 % low at 2π/4096 rad per count without it, 1.5 % with it).
    u is also moved to the sample times, the mean of u[k − 1] and u[k], since u[k] acts over
    [t_k, t_k + dt). v and a are then the Savitzky–Golay derivatives (docs/derivatives.md).
    Samples within a window of a reversal, of |v| ≤ v_min (default 5 % of the largest |v|), of
    the actuator at its limit or of a run's ends are left out; runs where the limit holds most
    moving samples are refused (the command does not say the torque there). The residual is
    returned (`rms`), not judged: it cannot tell a biased fit from a good one (a deadzone left
    out of the model gave J +13 % at an RMS of about 6 % of the torque's spread, about 2 % with
    it), so a model that may lack an effect is a question for `model diagnose` on the runs.
    """
    model, gain = (axis, axis.gain) if isinstance(axis, AxisModel) else (None, float(axis))
    a_all: list[Array] = []
    v_all: list[Array] = []
    tau_all: list[Array] = []
    saturated_all: list[NDArray[np.bool_]] = []
    for run in runs:
        nyquist = 0.5 / run.dt
        if not 0.0 < cutoff_hz < nyquist:
            raise ExperimentError(f"cutoff_hz must be in (0, {nyquist:g}) Hz, got {cutoff_hz}")
        sos = signal.butter(2, cutoff_hz, fs=1.0 / run.dt, output="sos")
        tau, saturated = _net_torque(run, model, gain)
        d = savgol(signal.sosfiltfilt(sos, run.q), run.dt, window_s=window_s)
        a_all.append(d.a)
        v_all.append(d.v)
        tau_all.append(signal.sosfiltfilt(sos, tau))
        saturated_all.append(saturated)
    v_cat = np.concatenate(v_all)
    floor = 0.05 * float(np.max(np.abs(v_cat))) if v_min is None else v_min
    moving, clear = [], []
    for v, saturated, run in zip(v_all, saturated_all, runs, strict=True):
        half = round(window_s / run.dt) // 2
        # The zero-phase filter's start-up at each end: 1/cutoff_hz. Kept, it had biased the
        # juggler's inertia 1.7 % low (the run starts with the loop's largest command).
        edge = math.ceil(1.0 / (cutoff_hz * run.dt))
        moving.append(_clear_of_reversals(v, floor, half, edge))
        clear.append(moving[-1] & ~_near(saturated, half))
    m = np.concatenate(clear)
    moving_count = int(np.concatenate(moving).sum())
    if moving_count and m.sum() < 0.5 * moving_count:
        limited = ", ".join(
            f"{run.name} {np.mean(~c[mv]):.0%}"
            for run, c, mv in zip(runs, clear, moving, strict=True)
            if mv.any()
        )
        raise ExperimentError(
            f"fit_inertia_friction: the actuator is at its limit (torque_saturation) for "
            f"{1.0 - m.sum() / moving_count:.0%} of the moving samples ({limited}): the "
            "command does not say the torque there. Excite more gently: a smaller amplitude "
            "or frequency, or a command limit (--u-max) within the actuator's"
        )
    a, v, tau = np.concatenate(a_all)[m], v_cat[m], np.concatenate(tau_all)[m]
    if v.size < 20 or not (np.any(v > 0) and np.any(v < 0)):
        raise ExperimentError(
            f"fit_inertia_friction: {v.size} usable samples; it needs motion both ways"
        )
    pos, neg = (v > 0).astype(float), (v < 0).astype(float)
    # Scale each parameter by the torque it explains, so the solver sees unit-sized unknowns.
    scale_j = float(np.std(tau)) / max(float(np.std(a)), 1e-12)
    scale_f = float(np.std(tau)) or 1.0
    scale_b = scale_f / float(np.max(np.abs(v)))

    def residual(x: Array) -> Array:
        j, fp, fn, b = x[0] * scale_j, x[1] * scale_f, x[2] * scale_f, x[3] * scale_b
        return np.asarray(j * a + fp * pos - fn * neg + b * v - tau) / scale_f

    sol = optimize.least_squares(
        residual, [1.0, 0.1, 0.1, 0.1], bounds=([1e-9, 0, 0, 0], [np.inf] * 4), method="trf"
    )
    j, fp, fn, b = sol.x * np.array([scale_j, scale_f, scale_f, scale_b])
    rms = float(np.sqrt(np.mean(sol.fun**2))) * scale_f
    return InertiaFrictionFit(float(j), float(fp), float(fn), float(b), rms, int(v.size))
