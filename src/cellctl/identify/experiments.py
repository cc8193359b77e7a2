"""Identification experiments on one rig axis, each recorded as `Run`s in the contract's CSV form.

An experiment drives an `AxisRig` (`cellctl.identify.rig`: the interface, the simulated axis,
the runs' CSV folder); each fit lives in a module of its own, and every name is importable from
here as well.

The experiments and their fits (the module that holds the fit in brackets), after the source
documents:

- `step_sweep` + `steady_state_curve` + `fit_friction_curve` (`friction_curve`): the juggler
  report's friction identification (seed 000, §4.2 and Appendix E). Open-loop input levels; for
  each, a kick in the level's direction to break stiction, then the level held until the
  velocity settles; the steady-state velocity is the mean velocity over the last part of the
  hold; Coulomb and viscous terms (optionally a power-law exponent) are fitted per direction to
  torque against velocity.
- `sine_excitation` + `fit_inertia_friction` (`sine_fit`): the CRS waist paper (seed 002).
  Closed-loop sinusoidal position tracking at several frequencies (0.5–5 rad/s there); inertia,
  Coulomb and viscous friction fitted simultaneously by nonlinear least squares to the
  recorded command.
- `free_decay` + `fit_free_decay` (`decay_fit`): the pendulum thesis (seed 001, appendix E).
  Released from rest with u = 0; viscous and Coulomb friction from the energy lost between
  turning points.

Units: q in [rad] or [m], v in [rad/s] or [m/s], time in [s], u in the rig's input unit (V, A,
N·m …), torques in [N·m] or [N] (gain · u).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from cellctl.geometry import Array
from cellctl.identify.decay_fit import FreeDecayFit, fit_free_decay
from cellctl.identify.derivatives import MIN_SAMPLES
from cellctl.identify.friction_curve import (
    DELTA_BOUNDS,
    MIN_CURVE_POINTS,
    SETTLED_TOLERANCE,
    STEADY_TAIL_S,
    V_MIN,
    DirectionFit,
    FrictionCurveFit,
    SteadyState,
    fit_friction_curve,
    steady_state_curve,
)
from cellctl.identify.rig import (
    AxisRig,
    ExperimentError,
    SimulatedAxis,
    check_column_names,
    save_runs,
)
from cellctl.identify.runs import Run
from cellctl.identify.sine_fit import PREFILTER_HZ, InertiaFrictionFit, fit_inertia_friction

__all__ = [
    "DELTA_BOUNDS",
    "DIVERGED_ERROR",
    "MIN_CURVE_POINTS",
    "PREFILTER_HZ",
    "SETTLED_TOLERANCE",
    "STEADY_TAIL_S",
    "VELOCITY_CUTOFF_HZ",
    "V_MIN",
    "AxisRig",
    "DirectionFit",
    "ExperimentError",
    "FreeDecayFit",
    "FrictionCurveFit",
    "InertiaFrictionFit",
    "SimulatedAxis",
    "SteadyState",
    "check_column_names",
    "fit_free_decay",
    "fit_friction_curve",
    "fit_inertia_friction",
    "free_decay",
    "pd_gains",
    "run_names",
    "save_runs",
    "sine_excitation",
    "steady_state_curve",
    "step_sweep",
]

VELOCITY_CUTOFF_HZ = 60.0  # [Hz] low-pass on the encoder difference for the servo's D term
DIVERGED_ERROR = 10.0  # [1] a sine run's tracking error past this × amplitude: not tracking


def _record(rig: AxisRig, u: Array, q0: float, name: str) -> Run:
    """An open-loop run: u[k] held over [t_k, t_k + dt), q[k] read at t_k; u[-1] does not show."""
    q = np.empty(u.size)
    q[0] = rig.reset(q0)
    for k in range(u.size - 1):
        q[k + 1] = rig.step(float(u[k]))
    return Run(name, np.arange(u.size, dtype=np.float64) * rig.dt, u.copy(), q)


def _samples(seconds: float, dt: float, what: str) -> int:
    if not (math.isfinite(seconds) and seconds >= 0.0):
        raise ExperimentError(f"{what} must be finite and ≥ 0 [s], got {seconds}")
    return round(seconds / dt)


def run_names(name: str, count: int) -> list[str]:
    """The names of a `count`-run experiment's runs, "{name}_00" … in order: what `step_sweep`
    and `sine_excitation` name theirs, and so what a folder of their CSVs holds."""
    return [f"{name}_{i:02d}" for i in range(count)]


# ---- the juggler's step sweep ---------------------------------------------------------------


def step_sweep(
    rig: AxisRig,
    levels: ArrayLike,
    *,
    hold_s: float = 4.0,
    kick: float,
    kick_s: float = 0.25,
    name: str = "step",
) -> list[Run]:
    """One open-loop run per input level (rig input unit), each from rest at q = 0.

    Each run is `kick`·sgn(level) for kick_s [s] (the juggler used 5 V for 0.25 s: it breaks
    stiction, so levels below the breakaway that can keep the axis moving do), then the level
    for hold_s [s]. Level 0 gets no kick. Runs are named by `run_names(name, …)`.
    """
    x = np.asarray(levels, dtype=np.float64)
    if x.ndim != 1 or x.size == 0 or not np.all(np.isfinite(x)):
        raise ExperimentError(f"step_sweep: levels must be a non-empty 1-D finite list, got {x}")
    if not (math.isfinite(kick) and kick >= 0.0):
        raise ExperimentError(f"step_sweep: kick must be a magnitude ≥ 0, got {kick}")
    n_kick = _samples(kick_s, rig.dt, "step_sweep: kick_s")
    n_hold = _samples(hold_s, rig.dt, "step_sweep: hold_s")
    if n_hold < MIN_SAMPLES:  # what a level's derivatives need
        raise ExperimentError(
            f"step_sweep: hold_s = {hold_s} s holds fewer than {MIN_SAMPLES} samples"
        )
    runs = []
    for run_name, level in zip(run_names(name, x.size), x.tolist(), strict=True):
        u = np.concatenate([np.full(n_kick, kick * np.sign(level)), np.full(n_hold, level)])
        runs.append(_record(rig, u, 0.0, run_name))
    return runs


# ---- the CRS paper's sinusoidal excitation --------------------------------------------------


def pd_gains(inertia: float, gain: float, bandwidth_hz: float) -> tuple[float, float]:
    """(kp, kd) of a PD loop with both closed-loop poles at 2π·bandwidth_hz on inertia/gain.

    kp in [input unit/rad], kd in [input unit/(rad/s)] (or per m).
    """
    if not (math.isfinite(bandwidth_hz) and bandwidth_hz > 0.0):
        raise ExperimentError(
            f"pd_gains: bandwidth_hz (--bandwidth) must be finite and > 0 Hz, got {bandwidth_hz}"
        )
    if gain == 0.0:
        raise ExperimentError("pd_gains: the model's gain is 0: no input moves the axis")
    w = 2.0 * math.pi * bandwidth_hz
    return inertia * w * w / gain, 2.0 * inertia * w / gain


def sine_excitation(
    rig: AxisRig,
    frequencies_rad_s: Sequence[float],
    amplitude: float,
    *,
    seconds_each: float | None = None,
    kp: float,
    kd: float,
    u_max: float = math.inf,
    name: str = "sine",
) -> list[Run]:
    """One closed-loop run per frequency: PD tracking of r(t) = amplitude·sin(ω·t) from q = 0.

    u = kp·(r − q_meas) + kd·(ṙ − v_est), clipped to ±u_max, with v_est the encoder difference
    low-passed at VELOCITY_CUTOFF_HZ; the recorded u is the command actually sent. Each run
    lasts seconds_each [s] (default: two periods, at least 4 s). Runs are `run_names(name, …)`.
    A loop that stops tracking (|r − q| above DIVERGED_ERROR times the amplitude, or a command
    that is not finite: gains that destabilize the axis, a delay they do not allow for) is
    refused where it happens, before its run is kept.
    """
    if not frequencies_rad_s:
        raise ExperimentError("sine_excitation: no frequencies")
    if not (math.isfinite(amplitude) and amplitude > 0.0):
        raise ExperimentError(f"sine_excitation: amplitude must be > 0, got {amplitude}")
    for label, value in (("kp (--kp)", kp), ("kd (--kd)", kd)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ExperimentError(f"sine_excitation: {label} must be finite and ≥ 0, got {value}")
    if not u_max > 0.0:  # NaN too
        raise ExperimentError(f"sine_excitation: u_max (--u-max) must be > 0, got {u_max}")
    dt = rig.dt
    alpha = dt / (dt + 1.0 / (2.0 * math.pi * VELOCITY_CUTOFF_HZ))
    runs = []
    names = run_names(name, len(frequencies_rad_s))
    for run_name, w in zip(names, frequencies_rad_s, strict=True):
        if not (math.isfinite(w) and w > 0.0):
            raise ExperimentError(f"sine_excitation: frequency {w} rad/s must be > 0")
        seconds = max(4.0 * math.pi / w, 4.0) if seconds_each is None else seconds_each
        n = _samples(seconds, dt, "sine_excitation: seconds_each")
        t = np.arange(n, dtype=np.float64) * dt
        r, r_dot = amplitude * np.sin(w * t), amplitude * w * np.cos(w * t)
        u, q = np.empty(n), np.empty(n)
        qm = q[0] = rig.reset(0.0)
        q_prev, v_est = qm, 0.0
        for k in range(n):
            qm = q[k]
            v_est += alpha * ((qm - q_prev) / dt - v_est)
            q_prev = qm
            cmd = kp * (r[k] - qm) + kd * (r_dot[k] - v_est)
            if not (math.isfinite(cmd) and abs(r[k] - qm) <= DIVERGED_ERROR * amplitude):
                raise ExperimentError(
                    f"sine_excitation: the closed loop stopped tracking at {w:g} rad/s: at "
                    f"t = {t[k]:.3g} s the position is {qm:.4g} against the reference "
                    f"{r[k]:.4g}, more than {DIVERGED_ERROR:g} × the amplitude {amplitude:g} "
                    f"(command {cmd:.4g}). The PD gains kp {kp:.4g}, kd {kd:.4g} do not "
                    "hold this axis: lower the bandwidth (--bandwidth) or give gains that do"
                )
            u[k] = min(max(cmd, -u_max), u_max)
            if k + 1 < n:
                q[k + 1] = rig.step(float(u[k]))
        runs.append(Run(run_name, t, u, q))
    return runs


# ---- the pendulum thesis's free decay -------------------------------------------------------


def free_decay(rig: AxisRig, q0: float, seconds: float, *, name: str = "free_decay") -> Run:
    """Release the axis from rest at q0 with u = 0 and record it for `seconds` [s]."""
    n = _samples(seconds, rig.dt, "free_decay: seconds")
    if n < MIN_SAMPLES:
        raise ExperimentError(f"free_decay: {seconds} s is fewer than {MIN_SAMPLES} samples")
    return _record(rig, np.zeros(n), q0, name)
