"""The sensor-space step: damped least squares with gradient projection for joint limits.

Given a task Jacobian J (m, n), m < n, and the task velocity u (m,) the outer loop wants,

    q̇ = J#·u + (I − J#·J)·(−k·∇H(q)),      J# = Jᵀ·(J·Jᵀ + λ²·I)⁻¹

J# is the damped pseudo-inverse: λ = 0 away from singularities, rising smoothly to `damping`
as the smallest singular value σ_min falls below `singular_region` (Nakamura's variable
damping), so near a singularity the step trades a little task error for bounded joint speed.
The second term moves the joints, within the task's null space, down the gradient of a cost
H(q): Liégeois' gradient projection. H is the joint-limit cost

    H(q) = ½·Σ ((q_i − mid_i) / half_range_i)^p,  p even (default 2)

counted only beyond `limit_activation` of each half range (x = (q − mid)/half_range, the cost
is ½·Σ ((|x| − a)/(1 − a))^p for |x| > a): a CRS drawing near its reach works with the shoulder
within 10 % of its limit, and a cost that pulled at every joint everywhere would tilt the pen
all the time. The caller may add a posture term to the gradient (the hybrid servo holds the pen
upright).
The projector is computed with the same damped J#, so the null-space motion leaves the task
velocity alone wherever J# is undamped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from cellctl.errors import ConfigError
from cellctl.geometry import Array


@dataclass(frozen=True)
class DlsSpec:
    """Damping and gradient-projection settings."""

    damping: float = 0.01  # [task unit/rad] λ at a singularity
    singular_region: float = 0.03  # [task unit/rad] σ_min below which damping starts
    limit_gain: float = 0.5  # [1/s] k: the step down ∇H of the joint-limit cost
    limit_power: int = 2  # even exponent p of the joint-limit cost
    limit_activation: float = 0.95  # [-] share a of each half range where the cost is zero

    def __post_init__(self) -> None:
        for name in ("damping", "singular_region", "limit_gain"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ConfigError(f"DlsSpec.{name}: must be finite and ≥ 0, got {value}")
        if not 0.0 <= self.limit_activation < 1.0:
            raise ConfigError(
                f"DlsSpec.limit_activation: must be in [0, 1), got {self.limit_activation}"
            )
        if self.limit_power < 2 or self.limit_power % 2:
            raise ConfigError(f"DlsSpec.limit_power: an even integer ≥ 2, got {self.limit_power}")


class DlsStep(NamedTuple):
    qdot: Array  # (n,) [rad/s] the joint velocity
    task_velocity: Array  # (m,) what J·q̇ delivers (differs from u only where damped)
    null_velocity: Array  # (n,) [rad/s] the projected gradient part of q̇
    sigma_min: float  # [task unit/rad] smallest singular value of J
    damping: float  # [task unit/rad] the λ used


def joint_limit_gradient(
    q: ArrayLike, lower: ArrayLike, upper: ArrayLike, power: int = 2, activation: float = 0.0
) -> Array:
    """∇H (n,) [1/rad] of the joint-limit cost H = ½·Σ ((|x| − a)/(1 − a))^p over |x| > a,
    x = (q − mid)/half_range."""
    qa, lo, hi = (np.asarray(x, dtype=float) for x in (q, lower, upper))
    half = 0.5 * (hi - lo)
    if np.any(half <= 0.0):
        raise ConfigError(
            f"joint_limit_gradient: every upper limit must exceed its lower: {lo}, {hi}"
        )
    x = (qa - 0.5 * (hi + lo)) / half
    excess = np.maximum(np.abs(x) - activation, 0.0) / (1.0 - activation)
    gradient: Array = 0.5 * power * np.sign(x) * excess ** (power - 1) / ((1.0 - activation) * half)
    return gradient


def dls_step(J: ArrayLike, u: ArrayLike, gradient: ArrayLike, spec: DlsSpec) -> DlsStep:
    """One step of the law above for the task Jacobian J (m, n), task velocity u (m,) and the
    cost gradient ∇H (n,) [1/rad] (the caller's weights already in it)."""
    Ja, ua, ga = (np.asarray(x, dtype=float) for x in (J, u, gradient))
    m, n = Ja.shape
    if ua.shape != (m,) or ga.shape != (n,):
        raise ValueError(f"dls_step: J is {Ja.shape}, so u must be ({m},) and gradient ({n},)")
    U, s, Vt = np.linalg.svd(Ja, full_matrices=False)
    sigma_min = float(s[-1])
    eps = spec.singular_region
    lam2 = 0.0 if sigma_min >= eps else (1.0 - (sigma_min / eps) ** 2) * spec.damping**2
    J_pinv = Vt.T @ np.diag(s / (s * s + lam2)) @ U.T  # (n, m)
    null = (np.eye(n) - J_pinv @ Ja) @ (-spec.limit_gain * ga)
    qdot = J_pinv @ ua + null
    return DlsStep(qdot, Ja @ qdot, null, sigma_min, math.sqrt(lam2))
