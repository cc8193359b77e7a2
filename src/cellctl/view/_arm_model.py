"""The arm as the viewer draws it: simple solids sized from the robot file's DH table, or the
meshes the robot file names.

Pure geometry, no viser. Craig's modified DH makes the drawing simple: the origin of frame i
in frame i−1 is (a_{i−1}, −sin α_{i−1}·d_i, cos α_{i−1}·d_i), whatever θ_i, so each link is a
fixed solid in the frame of the joint before it, and a pose only turns the joint frames. A body
with a mesh (the base in B, the link joint i moves in frame i) is drawn by its mesh alone, and
the solids fixed in its frame are left out; the tool point's sphere stays.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np

from cellctl.geometry import Array, quaternion_from_rotation, rotation_from_rpy
from cellctl.kinematics import ArmDescription, Visual, dh_transform

LINK_RADIUS_PER_REACH = 0.05  # [-] a link's radius as a share of the reach a2 + a3
JOINT_RADIUS_PER_REACH = 0.075  # [-] a joint housing's radius
JOINT_LENGTH_PER_REACH = 0.15  # [-] a joint housing's length along its axis
TOOL_TIP_RADIUS = 0.006  # [m] the sphere marking the tool point T
IDENTITY = (1.0, 0.0, 0.0, 0.0)  # w, x, y, z


class Solid(NamedTuple):
    """One solid of the arm, fixed in a joint frame."""

    frame: int  # DH frame it is fixed in: 0 the base B, i = 1…n joint i's frame
    kind: Literal["cylinder", "sphere"]
    role: Literal["link", "joint", "column", "tool"]  # what it is (its colour)
    position: tuple[float, float, float]  # [m] its centre in the frame
    wxyz: tuple[float, float, float, float]  # its orientation; a cylinder's axis is its z
    radius: float  # [m]
    length: float  # [m] a cylinder's length; 0 for a sphere


class MeshPart(NamedTuple):
    """One body's mesh, fixed in its frame."""

    frame: int  # 0 the base B, i = 1…n the link joint i moves (its DH frame)
    role: Literal["link", "column"]  # what it is (its default colour)
    mesh: Path
    scale: float  # [m] per mesh unit
    position: tuple[float, float, float]  # [m] the mesh's origin in the frame
    wxyz: tuple[float, float, float, float]
    color: tuple[int, int, int] | None  # None: the role's colour


def _wxyz_z_to(direction: Array) -> tuple[float, float, float, float]:
    """The rotation taking +z onto `direction` (unit), as w, x, y, z."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, direction)
    s, c = float(np.linalg.norm(axis)), float(z @ direction)
    if s < 1e-12:
        return IDENTITY if c > 0 else (0.0, 1.0, 0.0, 0.0)
    x, y, z = (math.sin(0.5 * math.atan2(s, c)) / s) * axis
    return (math.cos(0.5 * math.atan2(s, c)), float(x), float(y), float(z))


def wxyz(R: Array) -> tuple[float, float, float, float]:
    """A rotation matrix (3, 3) as viser's w, x, y, z quaternion."""
    x, y, z, w = quaternion_from_rotation(R)
    return (w, x, y, z)


def link_offsets(description: ArmDescription) -> list[Array]:
    """(3,) [m] per joint i = 1…n: the origin of frame i in frame i−1 (independent of θ_i)."""
    return [dh_transform(j.alpha, j.a, j.d, 0.0)[:3, 3] for j in description.joints]


def joint_transforms(description: ArmDescription, q: Array) -> list[Array]:
    """X_{i−1,i} (4, 4) for i = 1…n at joint angles q (n,) [rad]."""
    return [
        dh_transform(j.alpha, j.a, j.d, float(theta))
        for j, theta in zip(description.joints, q, strict=True)
    ]


def joint_frames(description: ArmDescription, q: Array) -> list[Array]:
    """X_Bi (4, 4) for i = 1…n: every joint frame in the base frame; the last is the tool T."""
    X = np.eye(4)
    frames = []
    for X_step in joint_transforms(description, q):
        X = X @ X_step
        frames.append(X)
    return frames


def arm_meshes(description: ArmDescription) -> list[MeshPart]:
    """The meshes the robot file names, each in its body's frame."""
    visuals: list[tuple[int, Literal["link", "column"], Visual | None]] = [
        (0, "column", description.base_visual)
    ]
    visuals += [(i, "link", j.visual) for i, j in enumerate(description.joints, start=1)]
    parts = []
    for frame, role, visual in visuals:
        if visual is not None:
            R = rotation_from_rpy(*visual.rpy)
            parts.append(
                MeshPart(frame, role, visual.mesh, visual.scale, visual.xyz, wxyz(R), visual.color)
            )
    return parts


def arm_solids(description: ArmDescription) -> list[Solid]:
    """The solids that draw the arm: the base column, a cylinder per link between consecutive
    joint origins, a housing along each joint axis and a sphere at the tool point; none of
    these but the sphere in the frame of a body that has a mesh (`arm_meshes`)."""
    meshed = {part.frame for part in arm_meshes(description)}
    return [
        solid
        for solid in _all_solids(description)
        if solid.frame not in meshed or solid.role == "tool"
    ]


def _all_solids(description: ArmDescription) -> list[Solid]:
    offsets = link_offsets(description)
    reach = sum(float(np.linalg.norm(o)) for o in offsets[1:-1]) or 0.5  # a2 + a3 [m]
    r_link = LINK_RADIUS_PER_REACH * reach
    r_joint, l_joint = JOINT_RADIUS_PER_REACH * reach, JOINT_LENGTH_PER_REACH * reach
    solids: list[Solid] = []
    column = description.base_column
    if column.radius > 0.0 and column.height > 0.0:
        solids.append(
            Solid(
                0,
                "cylinder",
                "column",
                (0.0, 0.0, column.height / 2),
                (1.0, 0.0, 0.0, 0.0),
                column.radius,
                column.height,
            )
        )
    for i, offset in enumerate(offsets):
        length = float(np.linalg.norm(offset))
        if length > 1e-6:
            centre = (float(offset[0]) / 2, float(offset[1]) / 2, float(offset[2]) / 2)
            # the last link ends at the tool point: a slimmer pen-like link
            radius = r_link if i < len(offsets) - 1 else 0.5 * r_link
            solids.append(
                Solid(i, "cylinder", "link", centre, _wxyz_z_to(offset / length), radius, length)
            )
    for i in range(1, len(offsets)):  # joint 1's housing is the turret on the column
        solids.append(Solid(i, "cylinder", "joint", (0.0, 0.0, 0.0), IDENTITY, r_joint, l_joint))
    tip = (0.0, 0.0, 0.0)
    solids.append(Solid(len(offsets), "sphere", "tool", tip, IDENTITY, TOOL_TIP_RADIUS, 0.0))
    return solids
