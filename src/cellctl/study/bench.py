"""Step responses of a rig for a batch of controller settings at once.

The servo law is JointServo's for one joint, vectorized across the batch (the tests hold the two
to the same numbers):

    q̂ = encoder(q);  v̂ ← (1 − α)·v̂ + (α/dt)·(q̂ − q̂_prev),  α = dt / (dt + 1/(2π·f_c))
    τ_fb = Kp·(q_ref − q̂) + Kd·(0 − v̂)
    u = clip(τ_fb + compensation(t, q̂, v̂, τ_fb), ±torque_limit)

and the plant is the rig's true axis behind its amplifier (BatchAxisPlant). Every batch element
is an independent run of the same step.

Metrics, on the true position q (the simulation knows it; an experiment would use q̂):

- steady-state error [%]: mean |q_ref − q| over the last `settle` seconds, over the step size;
- rise time [s]: from 10 % to 90 % of the commanded step, first crossings; NaN when the axis
  never got to 90 % of the step (a PD that sticks short of it);
- rise time to the final value [s]: the same from 10 % to 90 % of the final value (the mean of
  q − q0 over the settle window), as MATLAB's stepinfo; NaN when the axis did not move.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from cellctl.control.friction_compensation import Compensation
from cellctl.dynamics.dc_motor import BatchAxisPlant
from cellctl.geometry import Array
from cellctl.study.rigs import Rig


class StepResponses(NamedTuple):
    """B step responses of one rig."""

    t: Array  # (N,) [s] time at the end of each servo tick
    q: Array  # (N, B) [rad] true position, relative to q0
    u: Array  # (N, B) [N·m] the servo's command (after the limit)
    error_pct: Array  # (B,) [%] steady-state error
    rise_time: Array  # (B,) [s] 10 → 90 % of the step, NaN if it never got to 90 %
    rise_time_final: Array  # (B,) [s] 10 → 90 % of the final value, NaN if it did not move


def step_responses(
    rig: Rig, compensation: Compensation | None, batch: int, *, keep: bool = False
) -> StepResponses:
    """B step responses of `rig` under PD plus `compensation` (whose parameters broadcast to B).

    With keep=False only the metrics are returned (q and u have no rows), which saves memory on
    large grids.
    """
    dt, n = rig.dt, round(rig.seconds / rig.dt)
    plant = BatchAxisPlant(
        rig.truth, rig.amplifier, batch=batch, dt=dt, substeps=rig.substeps, q0=rig.q0
    )
    alpha = dt / (dt + 1.0 / (2.0 * math.pi * rig.velocity_cutoff_hz))
    keep_v, gain_v = 1.0 - alpha, alpha / dt
    q_ref = rig.q0 + rig.step
    limit = rig.amplifier.torque_limit
    v_est = np.zeros(batch)
    q_prev: Array | None = None
    n_settle = max(round(rig.settle / dt), 1)
    rows = n if keep else 0
    q_log, u_log = np.empty((rows, batch)), np.empty((rows, batch))
    tail = np.empty((n_settle, batch))  # q − q0 over the settle window
    # Rise times are relative to the final value, known only at the end: keep the whole trace,
    # in float32 (rise times need no more).
    trace = np.empty((n, batch), dtype=np.float32)
    for k in range(n):
        q_meas = rig.encoder.read(plant.q)
        if q_prev is not None:
            v_est = keep_v * v_est + gain_v * (q_meas - q_prev)
        q_prev = q_meas
        fb = rig.kp * (q_ref - q_meas) - rig.kd * v_est
        tau = fb if compensation is None else fb + compensation.torque(k * dt, q_meas, v_est, fb)
        u = np.clip(tau, -limit, limit)
        plant.step(u)
        rel = plant.q - rig.q0
        trace[k] = rel
        if keep:
            q_log[k], u_log[k] = rel, u
        if k >= n - n_settle:
            tail[k - (n - n_settle)] = rel
    t = np.arange(1, n + 1, dtype=np.float64) * dt
    error = 100.0 * np.abs(rig.step - tail).mean(axis=0) / abs(rig.step)
    final = tail.mean(axis=0)
    sign = 1.0 if rig.step > 0.0 else -1.0
    to_step = rise_times(t, sign * trace, np.full(batch, abs(rig.step)))
    to_final = rise_times(t, sign * trace, sign * final)
    return StepResponses(t, q_log, u_log, error, to_step, to_final)


def rise_times(t: Array, trace: NDArray[np.floating[Any]], final: Array) -> Array:
    """(B,) [s] 10 % → 90 % of `final` (B,), first crossings in trace (N, B); NaN if final ≤ 0."""
    moved = final > 0.0
    safe = np.where(moved, final, 1.0)
    frac = trace / safe
    above10 = frac >= 0.1
    above90 = frac >= 0.9
    i10 = np.argmax(above10, axis=0)
    i90 = np.argmax(above90, axis=0)
    ok = moved & above10.any(axis=0) & above90.any(axis=0)
    out: Array = np.where(ok, t[i90] - t[i10], np.nan)
    return out
