"""The miscalibrated arm: the true geometry of the simulated CRS, unknown to its controller.

The controller's model is the robot file (robots/crs-a255.toml). The true arm differs from it
the way a real one does after assembly and a homing that is slightly off:

    a2 +3 mm, a3 −2 mm, d5 +2 mm      link lengths (shoulder→elbow, elbow→wrist, wrist→tip)
    joint 2 (shoulder) offset +0.5°   the encoder's zero: true θ2 = encoder θ2 + 0.5°

(the issue's example; `DEFAULT_MISCALIBRATION`). At the palette, 340–420 mm out, these move the
tip by about 2–4 mm, almost all in height, and the error changes along the path, so no constant
offset removes it. cells/lps-drawing.toml also sets the waist's (joint 1) zero off by +0.5°,
which swings the tip about 3 mm sideways, in the palette's plane (4–5 mm in all). The robot file
format has no joint-offset field, so the truth is built here from the model rather than as a
robots/ variant.

Only the kinematics differ: the plant's dynamics are the model's (a few millimetres of link
length change its inertias by about 1 %, which the PD servo does not notice). The controller
never sees a `TruthArm`; the simulated world uses it to place the tip, the contact and the
sensors, and the report uses its Jacobian as the truth an estimate is compared with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.kinematics import CrsGeometry, fk_batch, jacobian_batch


@dataclass(frozen=True)
class Miscalibration:
    """How the true arm differs from its model; lengths [m], offsets [rad]."""

    d1: float = 0.0  # [m] shoulder height
    a2: float = 0.003  # [m] shoulder → elbow
    a3: float = -0.002  # [m] elbow → wrist
    d5: float = 0.002  # [m] wrist → tool tip
    joint_offset: tuple[float, ...] = (0.0, math.radians(0.5), 0.0, 0.0, 0.0)  # [rad] (5,)

    def __post_init__(self) -> None:
        offset = tuple(float(v) for v in self.joint_offset)
        if len(offset) != 5 or not all(math.isfinite(v) for v in offset):
            raise ConfigError(
                f"Miscalibration.joint_offset: expected 5 finite angles [rad], got {offset}"
            )
        object.__setattr__(self, "joint_offset", offset)
        for name in ("d1", "a2", "a3", "d5"):
            value = getattr(self, name)
            if not math.isfinite(value) or abs(value) > 0.05:
                raise ConfigError(
                    f"Miscalibration.{name}: a length error within ±50 mm [m], got {value}"
                )


DEFAULT_MISCALIBRATION = Miscalibration()


class TruthArm:
    """The true kinematics: the model's geometry with the perturbations, on encoder angles q."""

    def __init__(self, model: CrsGeometry, error: Miscalibration = DEFAULT_MISCALIBRATION) -> None:
        self.error = error
        self.geometry = replace(
            model,
            d1=model.d1 + error.d1,
            a2=model.a2 + error.a2,
            a3=model.a3 + error.a3,
            d5=model.d5 + error.d5,
        )
        self._offset = np.array(error.joint_offset)

    def _q(self, q: ArrayLike) -> Array:
        qa = np.asarray(q, dtype=float)
        if qa.shape[-1:] != (5,):
            raise ValueError(f"q must be (5,) or (N, 5) joint angles [rad], got {qa.shape}")
        shifted: Array = np.atleast_2d(qa) + self._offset
        return shifted

    def X_BT(self, q: ArrayLike) -> Array:
        """The true tool pose (4, 4) [m] for encoder angles q (5,), or (N, 4, 4) for (N, 5)."""
        X: Array = fk_batch(self.geometry, self._q(q))
        return X[0] if np.ndim(q) == 1 else X

    def p_BT(self, q: ArrayLike) -> Array:
        """The true tip position (3,) [m] in B for q (5,)."""
        p: Array = self.X_BT(q)[..., :3, 3]
        return p

    def jacobian(self, q: ArrayLike) -> Array:
        """∂p_BT/∂q (3, 5) [m/rad] for q (5,), or (N, 3, 5): the tip's true linear Jacobian in B."""
        J: Array = jacobian_batch(self.geometry, self._q(q))[:, :3, :]
        return J[0] if np.ndim(q) == 1 else J
