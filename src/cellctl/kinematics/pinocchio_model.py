"""The DH chain as a pinocchio model (for dynamics and as an independent check), and its URDF."""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

from cellctl.geometry import Array
from cellctl.kinematics.description import ArmDescription, JointSpec, Visual

TOOL_FRAME = "tool"
_REFERENCE = {"base": pin.LOCAL_WORLD_ALIGNED, "tool": pin.LOCAL}  # the Jacobian's axes


def _placement(joint: JointSpec) -> pin.SE3:
    """Joint placement in its parent: RotX(α_{i−1})·TransX(a_{i−1})·TransZ(d_i).

    (RotZ(θ_i) commutes with TransZ(d_i), so the joint's rotation can follow the placement.)
    """
    ca, sa = math.cos(joint.alpha), math.sin(joint.alpha)
    R = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    return pin.SE3(R, np.array([joint.a, -sa * joint.d, ca * joint.d]))


def _inertia(joint: JointSpec) -> pin.Inertia:
    ixx, iyy, izz, ixy, ixz, iyz = joint.link.inertia
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return pin.Inertia(joint.link.mass, np.array(joint.link.com), inertia)


def build_model(desc: ArmDescription) -> pin.Model:
    """A pinocchio model with one revolute-z joint per DH row, link inertias, armature and limits.

    Frame "tool" is DH frame 5. Joint limits, velocity and torque limits are copied in; the
    reflected rotor inertia J_rotor·N² goes into model.armature, which pinocchio's ABA and CRBA
    include.
    """
    model = pin.Model()
    model.name = desc.name
    parent = 0
    for joint in desc.joints:
        parent = model.addJoint(parent, pin.JointModelRZ(), _placement(joint), joint.name)
        model.appendBodyToJoint(parent, _inertia(joint), pin.SE3.Identity())
        model.addFrame(
            pin.Frame(f"{joint.name}_link", parent, pin.SE3.Identity(), pin.FrameType.BODY)
        )
    model.addFrame(pin.Frame(TOOL_FRAME, parent, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model.lowerPositionLimit = np.array([j.lower for j in desc.joints])
    model.upperPositionLimit = np.array([j.upper for j in desc.joints])
    model.velocityLimit = np.array([j.max_velocity for j in desc.joints])
    model.effortLimit = np.array([j.max_torque for j in desc.joints])
    model.armature = np.array([j.armature for j in desc.joints])
    return model


class ToolChain:
    """The tool frame's pose and Jacobian at one q, through a model and a Data of its own."""

    def __init__(self, model: pin.Model) -> None:
        self._model = model
        self._data = model.createData()
        self._tool = model.getFrameId(TOOL_FRAME)

    def fk(self, q: Array) -> Array:
        """X_BT (4, 4) at q (5,)."""
        pin.framesForwardKinematics(self._model, self._data, q)
        return np.array(self._data.oMf[self._tool].homogeneous)

    def jacobian(self, q: Array, frame: str) -> Array:
        """(6, 5), linear rows first, in B's axes (frame "base") or the tool's ("tool")."""
        jacobian = pin.computeFrameJacobian(
            self._model, self._data, q, self._tool, _REFERENCE[frame]
        )
        return np.array(jacobian)


def urdf(desc: ArmDescription) -> str:
    """A URDF of the same chain: link i is DH frame i; joint origins carry the DH placements."""
    lines = [
        '<?xml version="1.0"?>',
        f"<robot name={quoteattr(desc.name)}>",
        *(
            ['  <link name="base">', *_visual_lines(desc.base_visual), "  </link>"]
            if desc.base_visual is not None
            else ['  <link name="base"/>']
        ),
    ]
    parent = "base"
    for joint in desc.joints:
        link = f"{joint.name}_link"
        xyz = " ".join(
            f"{v:.17g}"
            for v in (joint.a, -math.sin(joint.alpha) * joint.d, math.cos(joint.alpha) * joint.d)
        )
        ixx, iyy, izz, ixy, ixz, iyz = joint.link.inertia
        com = " ".join(f"{v:.17g}" for v in joint.link.com)
        lines += [
            f"  <link name={quoteattr(link)}>",
            "    <inertial>",
            f'      <origin xyz="{com}" rpy="0 0 0"/>',
            f'      <mass value="{joint.link.mass:.17g}"/>',
            f'      <inertia ixx="{ixx:.17g}" ixy="{ixy:.17g}" ixz="{ixz:.17g}" '
            f'iyy="{iyy:.17g}" iyz="{iyz:.17g}" izz="{izz:.17g}"/>',
            "    </inertial>",
            *_visual_lines(joint.visual),
            "  </link>",
            f'  <joint name={quoteattr(joint.name)} type="revolute">',
            f"    <parent link={quoteattr(parent)}/>",
            f"    <child link={quoteattr(link)}/>",
            f'    <origin xyz="{xyz}" rpy="{joint.alpha:.17g} 0 0"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{joint.lower:.17g}" upper="{joint.upper:.17g}" '
            f'effort="{joint.max_torque:.17g}" velocity="{joint.max_velocity:.17g}"/>',
            "  </joint>",
        ]
        parent = link
    lines += [
        f'  <link name="{TOOL_FRAME}"/>',
        '  <joint name="tool_fixed" type="fixed">',
        f"    <parent link={quoteattr(parent)}/>",
        f'    <child link="{TOOL_FRAME}"/>',
        '    <origin xyz="0 0 0" rpy="0 0 0"/>',
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(lines) + "\n"


def _visual_lines(visual: Visual | None) -> list[str]:
    """A link's <visual>: its mesh by absolute file URL, scaled to metres."""
    if visual is None:
        return []
    xyz, rpy = (" ".join(f"{v:.17g}" for v in vector) for vector in (visual.xyz, visual.rpy))
    url = visual.mesh.resolve().as_uri()
    return [
        "    <visual>",
        f'      <origin xyz="{xyz}" rpy="{rpy}"/>',
        f'      <geometry><mesh filename={quoteattr(url)} scale="{visual.scale:.17g} '
        f'{visual.scale:.17g} {visual.scale:.17g}"/></geometry>',
        "    </visual>",
    ]
