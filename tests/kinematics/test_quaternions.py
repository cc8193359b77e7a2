"""Quaternion ↔ rotation matrix: round trips, against pinocchio, near the 180° turns where the
trace-based formula alone loses precision."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from cellctl.geometry import quaternion_from_rotation, rotation_from_quaternion, so3_exp


def random_rotations(n: int, seed: int = 3) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    rotations = [so3_exp(w) for w in rng.normal(scale=2.0, size=(n, 3))]
    for axis in np.eye(3):  # half turns about each axis and about a diagonal: trace = -1
        rotations.append(so3_exp(np.pi * axis))
        rotations.append(so3_exp((np.pi - 1e-9) * axis))
    rotations.append(so3_exp(np.pi * np.ones(3) / np.sqrt(3)))
    return rotations


@pytest.mark.parametrize("R", random_rotations(40))
def test_round_trip_and_pinocchio_agree(R: np.ndarray) -> None:
    q = np.array(quaternion_from_rotation(R))
    assert abs(np.linalg.norm(q) - 1.0) < 1e-14
    assert q[3] >= 0.0
    np.testing.assert_allclose(rotation_from_quaternion(q), R, atol=1e-14)
    ref = pin.Quaternion(R).coeffs()  # x, y, z, w
    ref = ref if ref[3] >= 0 else -ref
    if abs(q[3]) > 1e-6:  # at exactly w = 0 both signs are the same rotation
        np.testing.assert_allclose(q, ref, atol=1e-13)


def test_interpolate_pose_is_geodesic_and_points_in_frames_inverts_each_frame() -> None:
    from cellctl.geometry import interpolate_pose, inverse, points_in_frames, transform

    X0 = transform(so3_exp([0.1, -0.2, 0.3]), [0.1, 0.2, 0.3])
    X1 = transform(so3_exp([0.4, 0.1, -0.2]), [0.3, 0.0, 0.1])
    mid = interpolate_pose(0.5, 0.0, X0, 1.0, X1)
    np.testing.assert_allclose(mid[:3, 3], [0.2, 0.1, 0.2])
    # half the relative rotation from X0, and the other half on to X1
    half = X0[:3, :3].T @ mid[:3, :3]
    np.testing.assert_allclose(half @ half, X0[:3, :3].T @ X1[:3, :3], atol=1e-12)
    np.testing.assert_allclose(interpolate_pose(2.0, 0.0, X0, 1.0, X1), X1, atol=1e-12)  # held
    p = np.array([[0.5, 0.1, 0.0], [0.0, -0.3, 0.2]])
    frames = np.stack([X0, X1])
    expected = [(inverse(X) @ np.r_[q, 1.0])[:3] for X, q in zip(frames, p, strict=True)]
    np.testing.assert_allclose(points_in_frames(p, frames), expected, atol=1e-15)


def test_transform_from_quaternion_normalizes_and_refuses_a_zero_quaternion() -> None:
    from cellctl.geometry import transform, transform_from_quaternion

    for R in random_rotations(10):
        q = 2.5 * np.array(quaternion_from_rotation(R))  # not unit: normalized first
        np.testing.assert_allclose(
            transform_from_quaternion(tuple(q), [0.1, -0.2, 0.3]),
            transform(R, [0.1, -0.2, 0.3]),
            atol=1e-14,
        )
    with pytest.raises(ValueError, match="has no rotation"):
        rotation_from_quaternion((0.0, 0.0, 0.0, 0.0))
