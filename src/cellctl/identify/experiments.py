"""Identification experiments on one rig axis, each recorded as `Run`s in the contract's CSV form.

An experiment drives an `AxisRig`: one sample period `dt`, `reset(q0)` to bring the axis to rest,
`step(u)` to hold the input u for one period and read the encoder. `SimulatedAxis` implements it
over `cellctl.dynamics.AxisPlant`; a driver for a real bench would implement the same three
members (servo to q0 and wait in `reset`, write the DAC and read the encoder in `step`), and
every experiment below would then run on the hardware unchanged.

The experiments and their fits, after the source documents:

- `step_sweep` + `steady_state_curve` + `fit_friction_curve`: the juggler report's friction
  identification (seed 000, §4.2 and Appendix E). Open-loop input levels; for each, a kick in
  the level's direction to break stiction, then the level held until the velocity settles; the
  steady-state velocity is the mean velocity over the last part of the hold; Coulomb and viscous
  terms (optionally a power-law exponent) are fitted per direction to torque against velocity.
- `sine_excitation` + `fit_inertia_friction`: the CRS waist paper (seed 002). Closed-loop
  sinusoidal position tracking at several frequencies (0.5–5 rad/s there); inertia, Coulomb and
  viscous friction fitted simultaneously by nonlinear least squares to the recorded command.
- `free_decay` + `fit_free_decay`: the pendulum thesis (seed 001, appendix E). Released from
  rest with u = 0; viscous and Coulomb friction from the energy lost between turning points.

Units: q in [rad] or [m], v in [rad/s] or [m/s], time in [s], u in the rig's input unit (V, A,
N·m …), torques in [N·m] or [N] (gain · u).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize, signal

from cellctl.dynamics import AxisPlant
from cellctl.effects import AxisModel, Coulomb, CoulombAsymmetric, Effect, Viscous, ViscousPower
from cellctl.errors import CellctlError
from cellctl.geometry import Array
from cellctl.identify.derivatives import SAVGOL_WINDOW_S, quantum, savgol
from cellctl.identify.runs import Run, save_run

STEADY_TAIL_S = 0.5  # [s] the steady-state velocity is the mean over this last part of a hold
MIN_CURVE_POINTS = 4  # steady-state points per direction a friction-curve fit needs
SETTLED_TOLERANCE = 0.01  # [1] a tail's two halves whose mean velocities differ more: unsettled
V_MIN = 0.1  # [unit/s] friction-curve points slower than this are at rest (the report's min_ssw)
DELTA_BOUNDS = (0.2, 4.0)  # [1] range of a fitted power-law exponent
VELOCITY_CUTOFF_HZ = 60.0  # [Hz] low-pass on the encoder difference for the servo's D term
DIVERGED_ERROR = 10.0  # [1] a sine run's tracking error past this × amplitude: not tracking
PREFILTER_HZ = 20.0  # [Hz] common low-pass on q and u before the inertia–friction fit


class ExperimentError(CellctlError, ValueError):
    """An experiment or fit cannot run as asked: the message names the argument or the data."""


# ---- the rig --------------------------------------------------------------------------------


class AxisRig(Protocol):
    """One axis an experiment can drive: what a real bench's driver would implement."""

    @property
    def dt(self) -> float:
        """The sample period [s]: each `step` holds the input this long."""
        ...

    def reset(self, q0: float = 0.0) -> float:
        """Bring the axis to rest at q0 [rad] or [m]; return the encoder reading there."""
        ...

    def step(self, u: float) -> float:
        """Hold the input u for one period; return the encoder reading at its end."""
        ...


class SimulatedAxis:
    """An `AxisRig` over AxisPlant: `substeps` plant steps per sample with the input held, and a
    floor-quantized encoder of resolution `quantum` [rad] or [m] (0: unquantized)."""

    def __init__(self, model: AxisModel, dt: float, quantum: float, substeps: int = 5) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ExperimentError(f"SimulatedAxis: dt must be finite and > 0 [s], got {dt}")
        if not (math.isfinite(quantum) and quantum >= 0.0):
            raise ExperimentError(f"SimulatedAxis: quantum must be finite and ≥ 0, got {quantum}")
        if substeps < 1:
            raise ExperimentError(f"SimulatedAxis: substeps must be ≥ 1, got {substeps}")
        check_column_names(model)
        self._dt = float(dt)
        self._quantum = float(quantum)
        self._substeps = int(substeps)
        self._plant = AxisPlant(model, self._dt / self._substeps)

    @property
    def model(self) -> AxisModel:
        """The simulated ("true") axis."""
        return self._plant.model

    @property
    def dt(self) -> float:
        """The sample period [s]."""
        return self._dt

    @property
    def quantum(self) -> float:
        """The encoder resolution [rad] or [m]."""
        return self._quantum

    def reset(self, q0: float = 0.0) -> float:
        """Place the axis at rest at q0, the input history zero; return the reading."""
        return self._measure(self._plant.reset(q0).q)

    def step(self, u: float) -> float:
        """Advance one sample period with u held; return the reading at its end."""
        q = self._plant.state.q
        for _ in range(self._substeps):
            q = self._plant.step(u).q
        return self._measure(q)

    def _measure(self, q: float) -> float:
        if self._quantum == 0.0:
            return q
        return math.floor(q / self._quantum) * self._quantum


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


def _column_name_problem(name: str) -> str | None:
    """Why `name` cannot head a CSV column that `load_run` reads back, or None if it can."""
    if not name.strip():
        return "is empty"
    if name != name.strip():  # the reader strips header cells, so the name would never match
        return "has spaces around it"
    for char in ',"\r\n':  # a separator, a quote or a line break splits or misparses the header
        if char in name:
            return f"holds {char!r}"
    return None


def check_column_names(model: AxisModel) -> None:
    """Refuse a model whose input or coordinate name cannot be a column of the runs' CSV
    (`save_run` writes the names as they are; `model diagnose` would then refuse its runs)."""
    for field in ("input", "coordinate"):
        name = getattr(model, field)
        problem = _column_name_problem(name)
        if problem is not None:
            raise ExperimentError(
                f"model {model.name!r}: field {field!r} = {name!r} {problem}, so the runs' CSV "
                "header could not name that column; use a plain name such as 'u' or 'q'"
            )


def save_runs(
    runs: Sequence[Run], directory: str | Path, model: AxisModel, comment: str = ""
) -> list[Path]:
    """Write each run as DIRECTORY/{run.name}.csv in the contract's form, with the model's
    input and coordinate column names; the directory is created. Returns the paths."""
    check_column_names(model)
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for run in runs:
        path = out / f"{run.name}.csv"
        save_run(run, path, model.input, model.coordinate, comment)
        paths.append(path)
    return paths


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
    for hold_s [s]. Level 0 gets no kick. Runs are named "{name}_{i:02d}".
    """
    x = np.asarray(levels, dtype=np.float64)
    if x.ndim != 1 or x.size == 0 or not np.all(np.isfinite(x)):
        raise ExperimentError(f"step_sweep: levels must be a non-empty 1-D finite list, got {x}")
    if not (math.isfinite(kick) and kick >= 0.0):
        raise ExperimentError(f"step_sweep: kick must be a magnitude ≥ 0, got {kick}")
    n_kick = _samples(kick_s, rig.dt, "step_sweep: kick_s")
    n_hold = _samples(hold_s, rig.dt, "step_sweep: hold_s")
    if n_hold < 16:
        raise ExperimentError(f"step_sweep: hold_s = {hold_s} s holds fewer than 16 samples")
    runs = []
    for i, level in enumerate(x.tolist()):
        u = np.concatenate([np.full(n_kick, kick * np.sign(level)), np.full(n_hold, level)])
        runs.append(_record(rig, u, 0.0, f"{name}_{i:02d}"))
    return runs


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
    lasts seconds_each [s] (default: two periods, at least 4 s). Runs are "{name}_{i:02d}".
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
    for i, w in enumerate(frequencies_rad_s):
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
        runs.append(Run(f"{name}_{i:02d}", t, u, q))
    return runs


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
    moving samples are refused (the command does not say the torque there), and so is a fit
    whose residual is more than MAX_RESIDUAL_SHARE of the torque's spread.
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


# ---- the pendulum thesis's free decay -------------------------------------------------------


def free_decay(rig: AxisRig, q0: float, seconds: float, *, name: str = "free_decay") -> Run:
    """Release the axis from rest at q0 with u = 0 and record it for `seconds` [s]."""
    n = _samples(seconds, rig.dt, "free_decay: seconds")
    if n < 16:
        raise ExperimentError(f"free_decay: {seconds} s is fewer than 16 samples")
    return _record(rig, np.zeros(n), q0, name)


class FreeDecayFit(NamedTuple):
    """Viscous and Coulomb friction from a free decay."""

    b: float  # [N·m·s/rad] or [N·s/m]
    fc: float  # [N·m] or [N]
    swings: int  # half swings (turning point to turning point) used
    amplitudes: Array  # (swings + 1,) positions of the turning points [rad] or [m]
    rms: float  # [N·m·rad] or [J] RMS residual of the energy balance

    def effects(self) -> tuple[Effect, Effect]:
        """viscous and coulomb for a model file."""
        return Viscous(b=self.b), Coulomb(fc=self.fc)


def _turning_points(
    q: Array, v: Array, v_eps: float, min_travel: float, edge: int = 0
) -> list[int]:
    """Sample indices of the turning points: the release, each reversal's extreme q, and the
    final rest, while each half swing travels at least min_travel.

    The first `edge` samples' v is not read: the release is a turning point by construction,
    and a smoothed v there comes from an end fit whose sign can be wrong (a Savitzky–Golay
    window of 5 to 17 samples gave +0.04 to +0.15 rad/s at a pendulum's release, above v_eps,
    a spurious first reversal whose short travel ended the list at once).
    """
    sign = np.sign(np.where(np.abs(v) > v_eps, v, 0.0))
    sign[:edge] = 0.0
    moving = np.flatnonzero(sign != 0)
    if moving.size == 0:
        return [0]
    points = [0]
    current, start = sign[moving[0]], int(moving[0])
    for k in moving[1:]:
        if sign[k] != current:
            segment = q[start : k + 1]
            points.append(start + int(np.argmax(segment) if current > 0 else np.argmin(segment)))
            current, start = sign[k], int(k)
    last = q[start:]
    points.append(start + int(np.argmax(last) if current > 0 else np.argmin(last)))
    kept = [points[0]]
    for p in points[1:]:
        if abs(q[p] - q[kept[-1]]) < min_travel:
            break
        kept.append(p)
    return kept


def fit_free_decay(run: Run, model: AxisModel, *, coulomb: bool = True) -> FreeDecayFit:
    """Viscous b and Coulomb fc of an axis released from rest (u = 0) under its conservative
    load (the model's gravity; its friction effects are ignored).

    At each turning point the axis is momentarily at rest, so between successive ones the
    potential energy lost is what friction dissipated:

        V(q_k) − V(q_k+1) = b·∫v²dt + fc·|q_k+1 − q_k|

    (the Coulomb work is fc times the distance travelled, known from the positions alone; the
    viscous work needs v, here Savitzky–Golay). One equation per half swing of the decay
    envelope; b, fc ≥ 0 by non-negative least squares. The inertia does not enter.
    """
    if not model.conservative_effects:
        raise ExperimentError(
            f"fit_free_decay: model {model.name!r} has no conservative effect (gravity): "
            "a free decay needs a restoring load"
        )
    d = savgol(run.q, run.dt)
    count = quantum(run.q)
    v_eps = max(3.0 * count / (20.0 * run.dt), 1e-9)  # slower than 3 counts in 20 samples: at rest
    edge = int(d.params["window"]) // 2  # the end fit's half window
    points = _turning_points(run.q, d.v, v_eps, min_travel=max(4.0 * count, 1e-9), edge=edge)
    unknowns = 2 if coulomb else 1
    need = 2 * unknowns  # an exact solve of as many swings as unknowns would fit anything
    if len(points) - 1 < need:
        raise ExperimentError(
            f"run {run.name}: {len(points) - 1} half swings (moving faster than {v_eps:.3g} "
            f"per s, each over 4 encoder counts); fitting {unknowns} friction terms needs at "
            f"least {need}: release it further from its rest position (--q0) or record longer "
            "(--seconds)"
        )
    grid = np.linspace(float(run.q.min()) - 1e-6, float(run.q.max()) + 1e-6, 4001)
    tau = np.asarray(model.conservative_torque(grid), dtype=np.float64)
    potential = np.concatenate([[0.0], np.cumsum(0.5 * (tau[1:] + tau[:-1]) * np.diff(grid))])
    energy = np.interp(run.q[points], grid, potential)
    v2 = d.v**2
    rows = []
    for k0, k1 in itertools.pairwise(points):
        viscous_work = float(np.trapezoid(v2[k0 : k1 + 1], dx=run.dt))
        travel = abs(float(run.q[k1] - run.q[k0]))
        rows.append([viscous_work, travel] if coulomb else [viscous_work])
    drop = -np.diff(energy)
    A = np.array(rows)
    coefs, _ = optimize.nnls(A, drop)
    rms = float(np.sqrt(np.mean((A @ coefs - drop) ** 2)))
    fc = float(coefs[1]) if coulomb else 0.0
    return FreeDecayFit(float(coefs[0]), fc, len(points) - 1, run.q[points].copy(), rms)
