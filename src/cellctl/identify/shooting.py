"""Multiple shooting: the model simulated over short windows, each from the measured state.

A closed-loop run cannot be simulated open-loop from its first sample: the model's small errors
accumulate where the real loop corrected them, and stick-slip makes the trajectory diverge. Short
windows, each started from the measured position and velocity with the measured input, compare
the model's dynamics and nothing else.

The gap (the report's `gap_before` / `gap_after`) is the RMS position error of these windows
divided by the RMS error of a constant-velocity prediction over the same windows: 0 when the
model predicts the motion, 1 when it predicts no better than "keep going as you are".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cellctl.effects import AxisModel
from cellctl.geometry import Array

V_REST = 1e-12  # [unit/s] below this a simulated axis counts as at rest


@dataclass(frozen=True)
class Windows:
    """M windows of W + 1 samples cut from measured runs."""

    q0: Array  # (M,) measured (smoothed) start positions
    v0: Array  # (M,) estimated start velocities
    u: Array  # (M, W) input over each step, delay already applied
    q: Array  # (M, W + 1) measured positions, q[:, 0] at the start
    dt: float  # [s]

    @property
    def count(self) -> int:
        return int(self.q0.shape[0])


def delayed(t: Array, u: Array, seconds: float) -> Array:
    """u(t − seconds) on the grid t, linearly interpolated, holding u[0] before the start."""
    if seconds == 0.0:
        return u
    shifted: Array = np.interp(t - seconds, t, u, left=u[0])
    return shifted


def simulate(model: AxisModel, windows: Windows, u: Array | None = None) -> Array:
    """Positions (M, W + 1) of the model over every window at once (vectorized across windows).

    One step per sample with the input held, Karnopp stick-slip as cellctl.dynamics.AxisPlant.
    `u` overrides the windows' (already delayed) input, (M, W).
    """
    u = windows.u if u is None else u
    dt, inertia = windows.dt, model.inertia
    q, v = windows.q0.copy(), windows.v0.copy()
    out = np.empty((q.shape[0], u.shape[1] + 1))
    out[:, 0] = q
    has_stiction = any(float(np.max(e.breakaway(0.0, 1.0))) > 0.0 for e in model.friction_effects)
    for k in range(u.shape[1]):
        tau = model.actuator_torque(u[:, k], v) - model.conservative_torque(q)
        friction = model.friction_torque(q, v)
        stop = None
        if has_stiction:
            rest = np.abs(v) < V_REST
            if rest.any():
                push = np.sign(tau)
                held = rest & (np.abs(tau) <= model.breakaway(q, push))
                friction = np.where(
                    rest, np.where(held, tau, model.at_rest_friction(q, push)), friction
                )
                stop = held
        v_new = v + dt * (tau - friction) / inertia
        if has_stiction:  # friction stops the axis; it never reverses it within a step
            crossing = v * v_new < 0.0
            v_new = np.where(crossing if stop is None else crossing | stop, 0.0, v_new)
        # Trapezoidal position update: exact for the constant acceleration of a held input,
        # where semi-implicit Euler would lead the motion by half a step (and a fit would
        # then "find" a half-sample delay).
        q = q + 0.5 * dt * (v + v_new)
        v = v_new
        out[:, k + 1] = q
    return out


def gap(model: AxisModel, windows: Windows, u: Array | None = None) -> float:
    """The disagreement measure: window RMS error relative to constant-velocity prediction;
    inf when the model's simulation diverges (overflows) in any window."""
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging model is an answer here
        predicted = simulate(model, windows, u)
        err = predicted[:, 1:] - windows.q[:, 1:]
        rms = float(np.sqrt(np.mean(err**2)))
    if not np.isfinite(rms):
        return float("inf")
    steps = np.arange(1, windows.q.shape[1]) * windows.dt
    naive = windows.q0[:, None] + windows.v0[:, None] * steps[None, :] - windows.q[:, 1:]
    return rms / max(float(np.sqrt(np.mean(naive**2))), 1e-300)
