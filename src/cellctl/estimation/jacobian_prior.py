"""A model prior for an estimated sensor Jacobian: the model's Jacobian turned into the sensor's
frame by a rotation learnt from the estimate itself.

The LPS measures the tip in its own frame S, whose orientation against the robot base B the
sensor servo is not told. Once an exploration has given a full estimate Ĵ_S at q, the rotation
R_SB that best carries the model's linear Jacobian J_B(q) onto it is the orthogonal Procrustes
(Kabsch) solution of min ‖Ĵ_S − R·J_B‖_F over rotations. R̂_SB·J_B(q) is then a prior that
follows the configuration: the model's geometry is a few millimetres off, so the prior is about
1 % off in shape, where an estimate held from the past drifts by 20–40 % as the arm moves across
the palette. An estimator regularised towards it (`WindowedJacobian.set_prior`, or
`ModelCorrectedJacobian`, which learns only the prior's error) takes the data
where the motion excites them and the model where it does not.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from cellctl.estimation.jacobian_base import JacobianEstimateError
from cellctl.geometry import Array


def fit_rotation(J_S: ArrayLike, J_B: ArrayLike) -> Array:
    """R_SB (3, 3), det +1, minimising ‖J_S − R_SB·J_B‖_F for two (3, n) Jacobians, or for the
    same n tip increments as measured in S and as the model predicts them in B."""
    a, b = np.asarray(J_S, dtype=float), np.asarray(J_B, dtype=float)
    if a.shape != b.shape or a.shape[0] != 3:
        raise JacobianEstimateError(
            f"fit_rotation: two (3, n) Jacobians needed, got {a.shape} and {b.shape}"
        )
    u, _, vt = np.linalg.svd(a @ b.T)
    d = 1.0 if np.linalg.det(u @ vt) >= 0.0 else -1.0
    R: Array = u @ np.diag([1.0, 1.0, d]) @ vt
    return R
