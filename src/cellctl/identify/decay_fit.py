"""The pendulum thesis's friction fit (seed 001, appendix E), from the run of
`cellctl.identify.experiments.free_decay`: released from rest with u = 0, viscous and Coulomb
friction from the energy lost between turning points.

Units: q in [rad] or [m], torques in [N·m] or [N], energies in [N·m·rad] or [J].
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import numpy as np
from scipy import optimize

from cellctl.effects import AxisModel, Coulomb, Effect, Viscous
from cellctl.geometry import Array
from cellctl.identify.derivatives import quantum, savgol
from cellctl.identify.rig import ExperimentError
from cellctl.identify.runs import Run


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
