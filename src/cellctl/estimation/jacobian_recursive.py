"""Recursive Jacobian estimators: Broyden's rank-one update and RLS with forgetting.

Both fold in one increment per sample at a fixed cost, and both leave the estimate alone in
joint directions the increments do not move (Broyden by construction; RLS because its gain is
zero there), which is what an arm drawing in a plane needs.

- Broyden: J ← J + β·(Δf − J·Δq)·Δqᵀ / (Δqᵀ·Δq). Corrects only along the latest increment, by
  the share β of the prediction error: simple, and as noisy as a single increment.
- RLS with forgetting λ: the least-squares fit over all increments, weighted λᵏ by age (an
  effective memory of 1/(1 − λ) increments). Its covariance P grows without bound in unexcited
  directions under forgetting ("wind-up"), after which one noisy increment there would throw the
  estimate far off; forgetting is therefore applied only while trace(P) stays below `max_trace`.

Both keep an exponentially weighted information matrix Σ λᵏ·Δq·Δqᵀ for the trust report (its
condition and least excitation) and an exponentially weighted RMS of the a-priori prediction
error Δf − J·Δq as the residual.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from cellctl.estimation.jacobian_base import (
    JacobianEstimateError,
    JacobianEstimator,
    excitation_report,
)
from cellctl.geometry import Array


class _Recursive(JacobianEstimator):
    """The information matrix and residual that both recursive estimators report."""

    def __init__(
        self,
        J0: ArrayLike,
        *,
        forgetting: float,
        stride: int,
        max_condition: float,
        min_excitation: float,
    ) -> None:
        super().__init__(
            J0, stride=stride, max_condition=max_condition, min_excitation=min_excitation
        )
        if not 0.0 < forgetting <= 1.0:
            raise JacobianEstimateError(f"forgetting must be in (0, 1], got {forgetting}")
        self.forgetting = float(forgetting)  # [-] weight of an increment one step older
        self._information = np.zeros((self.n, self.n))
        self._weight = 0.0  # Σ λᵏ: the effective number of increments
        self._residual_sq = 0.0

    def _track(self, dq: Array, error: Array) -> None:
        lam = self.forgetting
        self._information = lam * self._information + np.outer(dq, dq)
        self._weight = lam * self._weight + 1.0
        self._residual_sq += (float(np.mean(error**2)) - self._residual_sq) / self._weight

    def _report(self) -> tuple[float, float, float]:
        if self._weight == 0.0:
            return math.inf, 0.0, 0.0
        condition, excitation = excitation_report(self._information, self._weight)
        return condition, excitation, math.sqrt(self._residual_sq)


class BroydenJacobian(_Recursive):
    """Broyden's update with step share β; increments shorter than `min_step` [rad] are skipped
    (their Δf is mostly sensor noise)."""

    def __init__(
        self,
        J0: ArrayLike,
        *,
        gain: float = 0.3,
        min_step: float = 1e-5,
        forgetting: float = 0.98,
        stride: int = 1,
        max_condition: float = 100.0,
        min_excitation: float = 1e-4,
    ) -> None:
        super().__init__(
            J0,
            forgetting=forgetting,
            stride=stride,
            max_condition=max_condition,
            min_excitation=min_excitation,
        )
        if not 0.0 < gain <= 1.0:
            raise JacobianEstimateError(f"gain must be in (0, 1], got {gain}")
        if not min_step >= 0.0:
            raise JacobianEstimateError(f"min_step must be ≥ 0 [rad], got {min_step}")
        self.gain = float(gain)
        self.min_step = float(min_step)  # [rad]

    def _fold(self, dq: Array, df: Array) -> None:
        error = df - self._J @ dq
        self._track(dq, error)
        step_sq = float(dq @ dq)
        if step_sq > self.min_step**2:
            self._J = self._J + self.gain * np.outer(error, dq) / step_sq


class RlsJacobian(_Recursive):
    """Recursive least squares with exponential forgetting, all sensor rows sharing one P."""

    def __init__(
        self,
        J0: ArrayLike,
        *,
        forgetting: float = 0.99,
        initial_covariance: float = 1e10,
        max_trace: float = 1e8,
        stride: int = 1,
        max_condition: float = 100.0,
        min_excitation: float = 1e-4,
    ) -> None:
        super().__init__(
            J0,
            forgetting=forgetting,
            stride=stride,
            max_condition=max_condition,
            min_excitation=min_excitation,
        )
        if not initial_covariance > 0.0:
            raise JacobianEstimateError(
                f"initial_covariance must be > 0 [1/rad²], got {initial_covariance}"
            )
        if not max_trace > 0.0:
            raise JacobianEstimateError(f"max_trace must be > 0 [1/rad²], got {max_trace}")
        # P's scale says how far J0 is trusted: P0 = c·I weighs J0 like an increment of 1/√c
        # [rad] in every direction.
        self._P = initial_covariance * np.eye(self.n)  # [1/rad²]
        self.max_trace = float(max_trace)

    def _fold(self, dq: Array, df: Array) -> None:
        error = df - self._J @ dq
        self._track(dq, error)
        # Forget only while P is bounded: past max_trace this step is plain least squares.
        lam = self.forgetting if float(np.trace(self._P)) < self.max_trace else 1.0
        Pdq = self._P @ dq
        gain = Pdq / (lam + float(dq @ Pdq))
        self._J = self._J + np.outer(error, gain)
        P = (self._P - np.outer(gain, Pdq)) / lam
        self._P = 0.5 * (P + P.T)  # keep it symmetric against rounding
