"""What every Jacobian estimator shares: increments of (q, f) samples and a trust report.

The estimated Jacobian maps joint increments to sensor increments, Δf ≈ J·Δq (seed 002, the
end-effector control paper: J = DF·DQ⁺). The increments are taken `stride` samples apart rather
than between neighbours: a sensor's noise enters an increment twice whatever its length, while
the signal grows with it, so at a 200 Hz LPS a stride of 5–10 samples (25–50 ms) buys an order of
magnitude of signal to noise and loses nothing to the Jacobian's change over that time.

Every estimator reports how far its estimate can be trusted (`JacobianEstimate`):

- `condition`: σ_max/σ_min of the joint increments it has seen (its information matrix); large
  means some joint direction is barely excited and the estimate there is the prior's.
- `excitation`: σ_min as an RMS joint increment [rad]: how much the least excited direction moved.
- `residual`: RMS of Δf − J·Δq over recent increments, in sensor units: what J fails to explain
  (noise, and the Jacobian's change with the configuration).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections import deque
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from cellctl.errors import CellctlError
from cellctl.geometry import Array


class JacobianEstimateError(CellctlError):
    """A Jacobian estimator was built or fed with inputs of the wrong shape or value."""


class JacobianEstimate(NamedTuple):
    """One estimate and how far to trust it."""

    J: Array  # (m, n) [sensor unit / rad] read-only
    condition: float  # [-] σ_max/σ_min of the excitation seen; inf before all directions moved
    excitation: float  # [rad] RMS increment along the least excited joint direction
    residual: float  # [sensor unit] RMS of Δf − J·Δq over recent increments
    increments: int  # increments folded in so far
    trusted: bool  # condition and excitation within the estimator's bounds


def frobenius_error(J_estimate: ArrayLike, J_true: ArrayLike) -> float:
    """‖Ĵ − J‖_F / ‖J‖_F [-]: the relative error the tests and reports use."""
    a, b = np.asarray(J_estimate, dtype=float), np.asarray(J_true, dtype=float)
    if a.shape != b.shape:
        raise JacobianEstimateError(f"frobenius_error: shapes differ, {a.shape} vs {b.shape}")
    scale = float(np.linalg.norm(b))
    if scale == 0.0:
        raise JacobianEstimateError("frobenius_error: the true Jacobian is zero")
    return float(np.linalg.norm(a - b)) / scale


def excitation_report(information: Array, count: float) -> tuple[float, float]:
    """(condition, excitation [rad]) of an information matrix Σ Δq·Δqᵀ over `count` increments."""
    eig = np.linalg.eigvalsh(information)
    lo, hi = max(float(eig[0]), 0.0), max(float(eig[-1]), 0.0)
    condition = math.sqrt(hi / lo) if lo > 0.0 else math.inf
    excitation = math.sqrt(lo / count) if count > 0 else 0.0
    return condition, excitation


class JacobianEstimator(ABC):
    """Base: validates samples, forms strided increments, keeps the trust bounds.

    Subclasses implement `_fold(dq, df)` (one increment into the estimate) and `_report()`.
    """

    def __init__(
        self,
        J0: ArrayLike,
        *,
        stride: int = 1,
        max_condition: float = 100.0,
        min_excitation: float = 1e-4,
    ) -> None:
        J = np.array(J0, dtype=float)
        if J.ndim != 2 or not np.all(np.isfinite(J)):
            raise JacobianEstimateError(f"J0 must be a finite (m, n) matrix, got shape {J.shape}")
        if stride < 1:
            raise JacobianEstimateError(f"stride must be ≥ 1 sample, got {stride}")
        if not max_condition > 1.0:
            raise JacobianEstimateError(f"max_condition must be > 1, got {max_condition}")
        if not min_excitation >= 0.0:
            raise JacobianEstimateError(f"min_excitation must be ≥ 0 [rad], got {min_excitation}")
        self.m, self.n = J.shape
        self._J = J
        self.stride = stride
        self.max_condition = float(max_condition)  # [-] beyond: not trusted
        self.min_excitation = float(min_excitation)  # [rad] below: not trusted
        self._history: deque[tuple[Array, Array]] = deque(maxlen=stride)
        self.increments = 0

    @property
    def J(self) -> Array:
        """The current estimate (m, n), a read-only copy."""
        J = self._J.copy()
        J.flags.writeable = False
        return J

    def update(self, q: ArrayLike, f: ArrayLike) -> JacobianEstimate:
        """Fold in one sample: joint angles q (n,) [rad] and the sensor reading f (m,) taken at
        the same instant. Returns the estimate after it."""
        qa, fa = np.array(q, dtype=float), np.array(f, dtype=float)
        if qa.shape != (self.n,) or not np.all(np.isfinite(qa)):
            raise JacobianEstimateError(f"q must be {self.n} finite joint angles, got {qa!r}")
        if fa.shape != (self.m,) or not np.all(np.isfinite(fa)):
            raise JacobianEstimateError(f"f must be {self.m} finite sensor values, got {fa!r}")
        if len(self._history) == self.stride:
            q_old, f_old = self._history[0]
            self._fold(qa - q_old, fa - f_old)
            self.increments += 1
        self._history.append((qa, fa))
        return self.estimate()

    def estimate(self) -> JacobianEstimate:
        condition, excitation, residual = self._report()
        trusted = condition <= self.max_condition and excitation >= self.min_excitation
        return JacobianEstimate(self.J, condition, excitation, residual, self.increments, trusted)

    @abstractmethod
    def _fold(self, dq: Array, df: Array) -> None:
        """One increment Δq (n,) [rad], Δf (m,) into the estimate."""

    @abstractmethod
    def _report(self) -> tuple[float, float, float]:
        """(condition, excitation [rad], residual [sensor unit]) of the current estimate."""
