"""The Fastrak's Euler angles ↔ rotation matrices and quaternions (pure maths, SI: radians).

The Fastrak reports the receiver's orientation in the source frame as azimuth, elevation, roll:
a rotation about z by the azimuth, then about the new y by the elevation, then about the new x
by the roll (intrinsic z-y-x). The user manual's attitude matrix (Appendix C, "Attitude Matrix")
has as its columns the receiver's x, y and z axes in the source frame, and equals

    R_SR = Rz(azimuth) @ Ry(elevation) @ Rx(roll),

whose first column is (cA·cE, sA·cE, −sE), as the manual prints it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from cellctl import geometry
from cellctl.geometry import Array, rot_x, rot_y, rot_z

# Below this |cos(elevation)| the azimuth and roll are not separable (gimbal lock).
_GIMBAL_LOCK_COS = 1e-9


class EulerAngles(NamedTuple):
    """Fastrak orientation angles [rad]: z-y-x intrinsic, as the device reports them."""

    azimuth: float  # [rad] about the source z axis, in [−π, π]
    elevation: float  # [rad] about the rotated y axis, in [−π/2, π/2]
    roll: float  # [rad] about the receiver x axis, in [−π, π]


def rotation_from_euler(angles: EulerAngles | tuple[float, float, float]) -> Array:
    """R_SR (3, 3) of azimuth, elevation, roll [rad]."""
    azimuth, elevation, roll = angles
    return rot_z(azimuth) @ rot_y(elevation) @ rot_x(roll)


def euler_from_rotation(R_SR: ArrayLike) -> EulerAngles:
    """Azimuth, elevation, roll [rad] of a rotation matrix (3, 3); at elevation ±90° the roll
    is taken as 0 and the whole turn about z is given to the azimuth."""
    R = np.asarray(R_SR, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"a rotation matrix is (3, 3), got shape {R.shape}")
    sin_el = float(np.clip(-R[2, 0], -1.0, 1.0))
    elevation = math.asin(sin_el)
    if math.hypot(R[0, 0], R[1, 0]) > _GIMBAL_LOCK_COS:
        azimuth = math.atan2(R[1, 0], R[0, 0])
        roll = math.atan2(R[2, 1], R[2, 2])
    else:
        azimuth = math.atan2(-R[0, 1], R[1, 1])
        roll = 0.0
    return EulerAngles(azimuth, elevation, roll)


def quaternion_from_rotation(R_AB: ArrayLike) -> Array:
    """Unit quaternion (4,) in x, y, z, w order of a rotation matrix (3, 3), with w ≥ 0."""
    return np.array(geometry.quaternion_from_rotation(R_AB))
