"""Kinematics of the CRS chain: DH model, closed-form FK/Jacobian, analytic IK, pinocchio, URDF."""

from cellctl.kinematics.description import (
    ArmDescription,
    BaseColumn,
    JointSpec,
    LinkInertial,
    Visual,
    load_description,
    parse_description,
)
from cellctl.kinematics.dh import CrsGeometry, dh_transform
from cellctl.kinematics.fk import fk_batch
from cellctl.kinematics.ik import BRANCHES, IKSolution, ik_batch, solve_ik
from cellctl.kinematics.jacobian import FRAMES, jacobian_batch

__all__ = [
    "BRANCHES",
    "FRAMES",
    "ArmDescription",
    "BaseColumn",
    "CrsGeometry",
    "IKSolution",
    "JointSpec",
    "LinkInertial",
    "Visual",
    "dh_transform",
    "fk_batch",
    "ik_batch",
    "jacobian_batch",
    "load_description",
    "parse_description",
    "solve_ik",
]
