"""Windowed least squares: J = DF·DQ⁺ over the last `window` increments (the seed's estimator).

DQ (n, w) holds the last w joint increments as columns, DF (m, w) the sensor increments. The
plain pseudo-inverse solution is DF·DQ⁺; where DQ leaves a joint direction unexcited (an arm
drawing in a plane moves its joints in a 2–3-dimensional subspace), DQ⁺ would set the estimate
to zero there. Instead the solve is pulled towards the previous estimate with a weight ρ:

    J = argmin ‖DF − J·DQ‖² + ρ·‖J − J_prev‖²  =  (DF·DQᵀ + ρ·J_prev)·(DQ·DQᵀ + ρ·I)⁻¹

so a direction excited by much more than √ρ is the data's, and one excited by much less keeps
what was learnt before. ρ = w·ridge², with `ridge` [rad] the RMS increment that counts as "some"
excitation. With `set_prior(J)` the pull is towards a given Jacobian instead (a model's, carried
along with the configuration): unexcited directions then follow the model, not a stale past
estimate. The conditioning check is on DQ itself: its σ_max/σ_min and σ_min as an RMS
increment, both reported; the estimate is `trusted` when they are within bounds.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import ArrayLike

from cellctl.estimation.jacobian_base import (
    JacobianEstimateError,
    JacobianEstimator,
    excitation_report,
)
from cellctl.geometry import Array


class WindowedJacobian(JacobianEstimator):
    """J = DF·DQ⁺ over a sliding window, regularised towards the previous estimate."""

    def __init__(
        self,
        J0: ArrayLike,
        *,
        window: int = 40,
        stride: int = 1,
        ridge: float = 1e-5,
        max_condition: float = 100.0,
        min_excitation: float = 1e-4,
    ) -> None:
        super().__init__(
            J0, stride=stride, max_condition=max_condition, min_excitation=min_excitation
        )
        if window < 1:
            raise JacobianEstimateError(f"window must be ≥ 1 increment, got {window}")
        if not ridge >= 0.0:
            raise JacobianEstimateError(f"ridge must be ≥ 0 [rad], got {ridge}")
        self.window = window
        self.ridge = float(ridge)  # [rad]
        self._dq: deque[Array] = deque(maxlen=window)
        self._df: deque[Array] = deque(maxlen=window)
        self._prior: Array | None = None

    def set_prior(self, J_prior: Array | None) -> None:
        """Regularise towards J_prior (m, n) from the next increment on; None: the previous
        estimate."""
        if J_prior is not None and np.shape(J_prior) != (self.m, self.n):
            raise JacobianEstimateError(
                f"prior must be ({self.m}, {self.n}), got {np.shape(J_prior)}"
            )
        self._prior = None if J_prior is None else np.array(J_prior, dtype=float)

    def _fold(self, dq: Array, df: Array) -> None:
        self._dq.append(dq)
        self._df.append(df)
        DQ, DF = np.array(self._dq).T, np.array(self._df).T  # (n, w), (m, w)
        rho = self._ridge_weight()
        lhs = DQ @ DQ.T + rho * np.eye(self.n)
        prior = self._J if self._prior is None else self._prior
        rhs = DF @ DQ.T + rho * prior
        # lhs is symmetric positive definite (ρ > 0) or at worst singular (ρ = 0, too few
        # increments): lstsq then gives the minimum-norm J, DF·DQ⁺ itself.
        self._J = np.linalg.lstsq(lhs, rhs.T, rcond=None)[0].T

    def _ridge_weight(self) -> float:
        """ρ: the window's increments times ridge², so that the pull is the same for a full
        window as for a part-filled one, relative to the data it holds."""
        return len(self._dq) * self.ridge**2

    def _report(self) -> tuple[float, float, float]:
        if not self._dq:
            return float("inf"), 0.0, 0.0
        DQ, DF = np.array(self._dq).T, np.array(self._df).T
        condition, excitation = excitation_report(DQ @ DQ.T, DQ.shape[1])
        residual = float(np.sqrt(np.mean((DF - self._J @ DQ) ** 2)))
        return condition, excitation, residual
