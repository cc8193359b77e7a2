"""A model's Jacobian corrected from the motion: J(q) = J_model(q) + ΔJ, ΔJ estimated.

The windowed estimator (`WindowedJacobian`) learns J itself, over a window that must be short
(0.1 s) because J changes by about 30 %/s as an arm crosses its workspace; a short window of
noisy sensor increments is a noisy estimate, noisier than a model a few millimetres off. What
the model gets wrong changes far more slowly than J does: a link a few millimetres long or
short, a reflector mounted off the tip, a sensor turned by a few degrees give an error ΔJ that
the model's own J_model(q) carries along with the configuration. So this estimator takes the
model as given and learns only its error, over a long window:

    r = Δf − ∫ J_model(q)·dq          (what the model does not explain; the integral is the
                                       model's tip motion between the increment's two ends)
    ΔJ = argmin ‖R − ΔJ·DQ‖² + ρ·‖ΔJ‖²,  ρ = w·ridge²

ΔJ is pulled to zero, so a direction the motion does not excite keeps the model's Jacobian, and
one it excites (an RMS increment well above `ridge` [rad] over the window) takes the data's
correction. Before `set_model` it is a plain `WindowedJacobian` (towards its previous
estimate), which is how an exploration learns the rotation that turns the model into the
sensor's frame (`jacobian_prior.fit_rotation`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from cellctl.estimation.jacobian_base import JacobianEstimate, JacobianEstimateError
from cellctl.estimation.jacobian_window import WindowedJacobian
from cellctl.geometry import Array

JacobianModel = Callable[[Array], Array]  # q (n,) [rad] -> J (m, n), the model in sensor units


class ModelCorrectedJacobian(WindowedJacobian):
    """J_model(q) + ΔJ, ΔJ by windowed ridge least squares on the model's residual increments."""

    def __init__(
        self,
        J0: ArrayLike,
        *,
        window: int = 20,
        correction_window: int = 200,
        stride: int = 1,
        ridge: float = 1e-3,
        max_condition: float = 100.0,
        min_excitation: float = 1e-4,
    ) -> None:
        super().__init__(
            J0,
            window=window,
            stride=stride,
            ridge=ridge,
            max_condition=max_condition,
            min_excitation=min_excitation,
        )
        if correction_window < 1:
            raise JacobianEstimateError(
                f"correction_window must be ≥ 1 increment, got {correction_window}"
            )
        self.correction_window = correction_window
        self._model: JacobianModel | None = None
        self._explained = np.zeros(self.m)  # [sensor unit] ∫ J_model·dq since set_model
        self._q_last: Array | None = None

    def set_model(self, model: JacobianModel) -> None:
        """From the next sample on, estimate the model's error: ΔJ starts at zero, the window
        starts empty (what came before estimated J itself, not ΔJ)."""
        self._model = model
        self._J = np.zeros((self.m, self.n))
        self.set_prior(np.zeros((self.m, self.n)))
        self._history.clear()
        self._dq = type(self._dq)(maxlen=self.correction_window)
        self._df = type(self._df)(maxlen=self.correction_window)
        self._explained = np.zeros(self.m)
        self._q_last = None

    def _ridge_weight(self) -> float:
        # Once the model is set, ΔJ is pulled to zero as hard from the first increment as a
        # full window would pull it: a few noisy increments must not move the model (with the
        # weight growing with the window, as in the plain estimator, they did: 1.5 % off right
        # after the exploration where the model alone was 0.7 %).
        if self._model is None:
            return super()._ridge_weight()
        return self.correction_window * self.ridge**2

    @property
    def correction(self) -> Array:
        """ΔJ (m, n), a read-only copy (zero before `set_model`: then J is estimated whole)."""
        dJ = self._J.copy() if self._model is not None else np.zeros((self.m, self.n))
        dJ.flags.writeable = False
        return dJ

    @property
    def J(self) -> Array:
        if self._model is None or self._q_last is None:
            return super().J
        J: Array = np.asarray(self._model(self._q_last), dtype=float) + self._J
        J.flags.writeable = False
        return J

    def update(self, q: ArrayLike, f: ArrayLike) -> JacobianEstimate:
        if self._model is None:
            return super().update(q, f)
        qa = np.array(q, dtype=float)
        if qa.shape != (self.n,) or not np.all(np.isfinite(qa)):
            raise JacobianEstimateError(f"q must be {self.n} finite joint angles, got {qa!r}")
        if self._q_last is not None:
            # The model's tip motion since the last sample, by the midpoint rule (samples are
            # milliradians apart, so its error is far below the sensor's noise).
            mid = 0.5 * (qa + self._q_last)
            self._explained = self._explained + self._model(mid) @ (qa - self._q_last)
        fa = np.array(f, dtype=float)
        if fa.shape != (self.m,):
            raise JacobianEstimateError(f"f must be {self.m} finite sensor values, got {fa!r}")
        self._q_last = qa
        return super().update(qa, fa - self._explained)
