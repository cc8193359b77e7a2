"""SE(3) helpers on homogeneous 4×4 numpy arrays, in monogram notation (X_AB: frame B in A)."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def rot_x(angle: float) -> Array:
    """Rotation about x by `angle` [rad], (3, 3)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> Array:
    """Rotation about y by `angle` [rad], (3, 3)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> Array:
    """Rotation about z by `angle` [rad], (3, 3)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> Array:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll) [rad], (3, 3): the roll-pitch-yaw of every file here."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def transform(rotation: ArrayLike, translation: ArrayLike) -> Array:
    """The homogeneous transform (4, 4) of a rotation (3, 3) and a translation (3,) [m]."""
    X = np.eye(4)
    X[:3, :3] = rotation
    X[:3, 3] = translation
    return X


def inverse(X_AB: ArrayLike) -> Array:
    """X_BA from X_AB, for one (4, 4) or a stack (..., 4, 4) of rigid transforms."""
    X = np.asarray(X_AB, dtype=float)
    R_T = np.swapaxes(X[..., :3, :3], -1, -2)
    out = np.zeros_like(X)
    out[..., :3, :3] = R_T
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", R_T, X[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def rotation_angle(R_AB: ArrayLike) -> Array:
    """Geodesic angle [rad] of rotation matrices (..., 3, 3); robust near 0 and π."""
    R = np.asarray(R_AB, dtype=float)
    cos = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    skew = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    sin = np.linalg.norm(skew, axis=-1) / 2.0
    angle: Array = np.arctan2(sin, cos)
    return angle


def tool_rotation_in_arm_plane(pitch: float, roll: float) -> tuple[float, ...]:
    """R_1T = RotX(−90°)·RotZ(pitch)·RotX(−90°)·RotZ(roll), row-major: the CRS tool's rotation
    seen after the waist, pitch being θ2 + θ3 + θ4 and roll θ5 (the IK's and the targets')."""
    cp, sp, cr, sr = math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
    return (cp * cr, -cp * sr, -sp, -sr, -cr, 0.0, -sp * cr, sp * sr, -cp)


def pitch_roll_target(position: ArrayLike, pitch: float, roll: float) -> Array:
    """X_BT for the CRS tool: tip at `position` [m] in B, approach in the arm's vertical plane.

    `pitch` [rad] is the tool's angle in the plane, the DH sum θ2 + θ3 + θ4 (0: approach points
    straight down; positive tilts the approach towards the base); `roll` [rad] is θ5 about the
    approach. The arm plane is the vertical plane through the base axis and `position`.
    """
    # R = RotZ(θ1)·R_1T written out on floats: it is on every setpoint's path, where five 3×3
    # numpy products cost 14 µs against 2.
    x, y, z = np.asarray(position, dtype=float).reshape(3).tolist()
    rho = math.hypot(x, y)
    c1, s1 = (x / rho, y / rho) if rho > 0.0 else (1.0, 0.0)
    a0, a1, a2, b0, b1, b2, *row2 = tool_rotation_in_arm_plane(pitch, roll)
    return np.array(
        [
            [c1 * a0 - s1 * b0, c1 * a1 - s1 * b1, c1 * a2 - s1 * b2, x],
            [s1 * a0 + c1 * b0, s1 * a1 + c1 * b1, s1 * a2 + c1 * b2, y],
            [*row2, z],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def so3_exp(w: ArrayLike) -> Array:
    """Rotation matrix of a rotation vector w (3,) [rad] (Rodrigues)."""
    # On floats: numpy's cost per call on a 3-vector was most of the time (≈ 10 → 2 µs).
    x, y, z = np.asarray(w, dtype=float).tolist()
    theta = math.sqrt(x * x + y * y + z * z)
    if theta < 1e-9:
        a, b = 1.0, 0.5  # I + K + K²/2
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta**2
    # I + a·K + b·K², K = [w]×: K² = w·wᵀ − |w|²·I.
    return np.array(
        [
            [1.0 - b * (z * z + y * y), b * (x * y) - a * z, b * (x * z) + a * y],
            [b * (x * y) + a * z, 1.0 - b * (z * z + x * x), b * (y * z) - a * x],
            [b * (x * z) - a * y, b * (y * z) + a * x, 1.0 - b * (y * y + x * x)],
        ]
    )


def so3_log(R: ArrayLike) -> Array:
    """Rotation vector (3,) [rad] of a rotation matrix; robust near 0 (not at exactly π)."""
    # On floats, as rotation_angle and the vee of the skew part (≈ 20 → 3 µs).
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(R, dtype=float).tolist()
    vx, vy, vz = r21 - r12, r02 - r20, r10 - r01
    angle = math.atan2(math.sqrt(vx * vx + vy * vy + vz * vz) / 2.0, (r00 + r11 + r22 - 1.0) / 2.0)
    scale = 0.5 if angle < 1e-9 else 0.5 * (angle / math.sin(angle))
    return np.array([vx * scale, vy * scale, vz * scale])


def quaternion_from_rotation(R: ArrayLike) -> tuple[float, float, float, float]:
    """The unit quaternion (x, y, z, w), w ≥ 0, of a rotation matrix (Shepperd's method: the
    largest of the four candidates is divided by, so no branch loses precision)."""
    m = np.asarray(R, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > max(m[0, 0], m[1, 1], m[2, 2]):
        s = 2.0 * math.sqrt(1.0 + trace)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    elif m[0, 0] >= m[1, 1] and m[0, 0] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = (0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s)
    norm = math.sqrt(sum(c * c for c in q)) * (1.0 if q[3] >= 0.0 else -1.0)
    return (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm)


def _quaternion_rows(q: Iterable[float]) -> tuple[float, ...]:
    """The rotation matrix of a quaternion (x, y, z, w), normalized first, row by row."""
    x, y, z, w = map(float, q)  # a tuple, a list or a (4,) array
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not norm > 0.0:
        raise ValueError(f"quaternion {[x, y, z, w]} has no rotation: its norm is {norm}")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return (
        *(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        *(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        *(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def rotation_from_quaternion(q: Iterable[float]) -> Array:
    """The rotation matrix (3, 3) of a quaternion (x, y, z, w); normalized first."""
    r = _quaternion_rows(q)
    return np.array([r[0:3], r[3:6], r[6:9]])


def transform_from_quaternion(q: Iterable[float], translation: Iterable[float]) -> Array:
    """The homogeneous transform (4, 4) of a quaternion (x, y, z, w), normalized first, and a
    translation (3,) [m]. On floats: it turns every tracker sample into X_SR (8 → 3 µs)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _quaternion_rows(q)
    px, py, pz = map(float, translation)
    return np.array(
        [[r00, r01, r02, px], [r10, r11, r12, py], [r20, r21, r22, pz], [0.0, 0.0, 0.0, 1.0]]
    )


def interpolate_pose(t: float, t0: float, X0: ArrayLike, t1: float, X1: ArrayLike) -> Array:
    """X(t) between two stamped poses (4, 4): linear in position, geodesic in rotation; held
    at the ends outside [t0, t1]."""
    A, B = np.asarray(X0, dtype=float), np.asarray(X1, dtype=float)
    s = 0.0 if t1 <= t0 else min(max((t - t0) / (t1 - t0), 0.0), 1.0)
    R0 = A[:3, :3]
    R = R0 @ so3_exp(s * so3_log(R0.T @ B[:3, :3]))
    return transform(R, A[:3, 3] + s * (B[:3, 3] - A[:3, 3]))


def points_in_frames(p_A: ArrayLike, X_AF: ArrayLike) -> Array:
    """Points (N, 3) given in A, each expressed in its own frame F: X_AF (N, 4, 4) → p_F (N, 3)."""
    X = np.asarray(X_AF, dtype=float)
    p = np.asarray(p_A, dtype=float)
    if len(p) == 0:
        return np.empty((0, 3))
    return np.asarray(np.einsum("nji,nj->ni", X[:, :3, :3], p - X[:, :3, 3]))
