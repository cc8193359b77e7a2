"""The CRS waist rig checked against the whole arm: JointServo (with its compensation hook) on
ArmPlant, all five joints servoed, the waist stepped 20°.

The waist rig simulates the waist alone (its mass-matrix inertia at the pose, the other joints
still). This runs the same settings on the full rigid-body arm, where the compensation goes
through `JointServo(compensation=...)` masked to joint 1. ArmPlant has no amplifier model, so
the rig is compared with its amplifier made ideal.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cellctl.control.friction_compensation import Dither, FrictionCompensation, ModelCompensator
from cellctl.dynamics.dc_motor import ServoAmplifier
from cellctl.geometry import Array
from cellctl.study.bench import step_responses
from cellctl.study.rigs import WAIST_POSE, Rig

WAIST = 0


class ArmCheck(NamedTuple):
    settings: list[str]
    arm_error_pct: list[float]  # [%] the full arm (JointServo + ArmPlant)
    rig_error_pct: list[float]  # [%] the waist rig, ideal amplifier


def _arm_step(rig: Rig, compensation: FrictionCompensation | None) -> tuple[Array, Array]:
    """(t (N,), waist angle − start (N,)) of one 20° waist step on the full arm."""
    from cellctl.control.arm_loop import joint_friction
    from cellctl.control.joint_servo import JointServo, PDGains
    from cellctl.dynamics.arm_plant import ArmPlant
    from cellctl.robots import load_arm

    arm = load_arm("crs-a255")
    joints = arm.description.joints
    q0 = np.array(WAIST_POSE)
    limit = np.array([j.max_torque for j in joints])
    plant = ArmPlant(
        arm.model,
        dt=rig.dt,
        torque_limit=limit,
        encoder_resolution=np.array([j.encoder_resolution for j in joints]),
        friction=joint_friction(arm),
        q0=q0,
    )
    servo = JointServo(
        arm.model,
        PDGains.from_bandwidth(arm.model, q0),
        dt=rig.dt,
        torque_limit=limit,
        compensation=compensation,
    )
    q_ref = q0.copy()
    q_ref[WAIST] += rig.step
    zero = np.zeros(len(joints))
    n = round(rig.seconds / rig.dt)
    waist = np.empty(n)
    for k in range(n):
        out = servo.update(plant.encoders(), q_ref, zero)
        waist[k] = plant.step(out.tau).q[WAIST] - q0[WAIST]
    return np.arange(1, n + 1, dtype=np.float64) * rig.dt, waist


def arm_check(rig: Rig, compensator: ModelCompensator, dither: tuple[float, float]) -> ArmCheck:
    """PD, PD + compensator, PD + dither on the arm and on the rig (ideal amplifier), phase 0."""
    n_joints = len(WAIST_POSE)
    mask = np.zeros(n_joints)
    mask[WAIST] = 1.0
    amplitude, frequency = dither
    names = ["PD", "PD + compensator", "PD + dither"]
    arm_options = [
        None,
        FrictionCompensation(compensator=compensator.with_scale(mask)),
        FrictionCompensation(Dither(amplitude * mask, frequency)),
    ]
    n_settle = round(rig.settle / rig.dt)
    arm_errors = []
    for option in arm_options:
        _, waist = _arm_step(rig, option)
        arm_errors.append(
            float(100.0 * np.abs(rig.step - waist[-n_settle:]).mean() / abs(rig.step))
        )
    ideal = rig.with_amplifier(ServoAmplifier(1.0, 0, rig.amplifier.torque_limit))
    rig_options = FrictionCompensation(
        Dither(np.array([0.0, 0.0, amplitude]), frequency),
        compensator.with_scale(np.array([0.0, 1.0, 0.0])),
    )
    rig_errors = step_responses(ideal, rig_options, 3).error_pct
    return ArmCheck(names, arm_errors, [float(e) for e in rig_errors])
