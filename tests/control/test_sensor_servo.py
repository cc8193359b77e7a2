"""Damped least squares with gradient projection, and the hybrid force/position servo law."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellctl.control.sensor_hybrid import HybridInput, HybridServo, HybridServoSpec
from cellctl.control.sensor_servo import DlsSpec, dls_step, joint_limit_gradient
from cellctl.errors import ConfigError
from cellctl.geometry import pitch_roll_target, rot_z
from cellctl.robots import load_arm

ARM = load_arm("crs-a255")
Q0 = ARM.ik(pitch_roll_target([0.42, 0.03, 0.06], 0.0, 0.0))[0]
J_B = ARM.jacobian(Q0)[:3]


def test_dls_is_the_pseudo_inverse_away_from_singularities() -> None:
    u = np.array([0.05, -0.02, 0.01])
    step = dls_step(J_B, u, np.zeros(5), DlsSpec())
    assert step.damping == 0.0
    np.testing.assert_allclose(step.qdot, np.linalg.pinv(J_B) @ u, atol=1e-12)
    np.testing.assert_allclose(step.task_velocity, u, atol=1e-12)


def test_dls_damps_near_a_singularity_and_bounds_the_joint_speed() -> None:
    J = np.array([[1.0, 0.0, 0.0], [0.0, 1e-4, 0.0]])  # nearly singular in its second row
    spec = DlsSpec(damping=0.05, singular_region=0.03)
    step = dls_step(J, np.array([0.0, 0.01]), np.zeros(3), spec)
    assert step.damping == pytest.approx(0.05 * math.sqrt(1 - (1e-4 / 0.03) ** 2))
    assert np.abs(step.qdot).max() < 0.01 / (2 * 0.05) + 1e-9  # σ/(σ² + λ²) ≤ 1/(2λ)
    undamped = np.linalg.pinv(J) @ np.array([0.0, 0.01])
    assert np.abs(undamped).max() == pytest.approx(100.0)


def test_gradient_projection_leaves_the_task_alone() -> None:
    gradient = np.array([0.3, -1.0, 0.5, 2.0, 1.0])
    u = np.array([0.02, 0.01, -0.01])
    with_g = dls_step(J_B, u, gradient, DlsSpec(limit_gain=1.0))
    np.testing.assert_allclose(J_B @ with_g.qdot, u, atol=1e-12)
    assert np.linalg.norm(with_g.null_velocity) > 0.1  # it did move the joints
    assert with_g.null_velocity @ gradient < 0  # downhill


def test_joint_limit_gradient_is_zero_inside_and_pushes_back_near_the_limits() -> None:
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    np.testing.assert_array_equal(joint_limit_gradient([0.5, -0.9], lo, hi, 2, 0.95), [0, 0])
    g = joint_limit_gradient([0.98, -0.99], lo, hi, 2, 0.95)
    assert g[0] > 0 and g[1] < 0 and abs(g[1]) > abs(g[0])
    # Without activation, the plain quadratic: ∇ = x / half_range.
    np.testing.assert_allclose(joint_limit_gradient([0.5, 0.0], lo, hi), [0.5, 0.0])


def test_a_joint_near_its_limit_is_driven_away_while_the_tip_holds() -> None:
    """Gradient projection on the arm: the shoulder starts 2 % of its range from the limit."""
    q = ARM.ik(pitch_roll_target([0.43, 0.0, 0.05], 0.0, 0.0))[0]
    q_start = q.copy()
    spec = DlsSpec(limit_gain=2.0, limit_activation=0.9)
    p0 = ARM.fk(q)[:3, 3]
    margin0 = min(q[1] - ARM.lower[1], ARM.upper[1] - q[1]) / (ARM.upper[1] - ARM.lower[1])
    for _ in range(200):
        J = ARM.jacobian(q)[:3]
        q = (
            q
            + 0.005
            * dls_step(
                J, np.zeros(3), joint_limit_gradient(q, ARM.lower, ARM.upper, 2, 0.9), spec
            ).qdot
        )
    margin = min(q[1] - ARM.lower[1], ARM.upper[1] - q[1]) / (ARM.upper[1] - ARM.lower[1])
    assert margin0 < 0.04 and margin > margin0 + 0.005, (margin0, margin, q_start, q)
    assert np.linalg.norm(ARM.fk(q)[:3, 3] - p0) < 1e-4  # the tip stayed (first order)


def _input(**changes: object) -> HybridInput:
    base = HybridInput(
        t=1.0,
        period=0.005,
        J_S=rot_z(0.4) @ J_B,
        R_SP=rot_z(0.4),
        v_ff_S=np.zeros(3),
        e_P=np.zeros(3),
        force_error=0.0,
        pressing=True,
    )
    return base._replace(**changes)


def test_hybrid_servo_presses_harder_by_moving_into_the_palette() -> None:
    servo = HybridServo(Q0, ARM.lower, ARM.upper, HybridServoSpec(dither_velocity=0.0))
    out = servo.update(_input(force_error=0.5))
    v_P = rot_z(0.4).T @ (rot_z(0.4) @ J_B @ out.v_ref)
    assert v_P[2] < 0 and abs(v_P[0]) < 1e-9 and abs(v_P[1]) < 1e-9
    # Off the paper the same force error does nothing; the height is position-controlled.
    lifted = HybridServo(Q0, ARM.lower, ARM.upper, HybridServoSpec(dither_velocity=0.0))
    out = lifted.update(_input(force_error=0.5, pressing=False, e_P=np.array([0, 0, 1e-3])))
    assert (J_B @ out.v_ref)[2] > 0


def test_hybrid_servo_follows_the_feedforward_and_corrects_in_plane() -> None:
    spec = HybridServoSpec(dither_velocity=0.0, position_integral=0.0)
    servo = HybridServo(Q0, ARM.lower, ARM.upper, spec)
    v_ff_S = rot_z(0.4) @ np.array([0.03, -0.01, 0.0])
    e_P = np.array([1e-4, 0.0, 0.0])
    out = servo.update(_input(v_ff_S=v_ff_S, e_P=e_P))
    v_P = J_B @ out.v_ref  # R_PS·J_S = J_B here: P's axes are B's
    np.testing.assert_allclose(v_P[:2], [0.03 + spec.position_gain * 1e-4, -0.01], atol=1e-9)
    q_ref, v_ref = servo.reference(1.0 + 0.005)  # carried on until the next sample
    np.testing.assert_allclose(q_ref, Q0 + 0.005 * out.v_ref)
    np.testing.assert_allclose(v_ref, out.v_ref)


def test_hybrid_servo_saturates_its_correction() -> None:
    spec = HybridServoSpec(dither_velocity=0.0, max_correction_speed=0.05)
    servo = HybridServo(Q0, ARM.lower, ARM.upper, spec)
    out = servo.update(_input(e_P=np.array([0.05, 0.0, 0.0])))  # 50 mm off
    assert np.linalg.norm(J_B @ out.v_ref) == pytest.approx(0.05, rel=1e-6)


def test_dither_stays_in_the_null_space() -> None:
    servo = HybridServo(Q0, ARM.lower, ARM.upper, HybridServoSpec(dither_velocity=0.2))
    out = servo.update(_input(t=1.1))
    assert np.linalg.norm(out.v_ref) > 0.05
    np.testing.assert_allclose(J_B @ out.v_ref, 0.0, atol=1e-12)


def test_specs_reject_bad_values() -> None:
    with pytest.raises(ConfigError, match="limit_power"):
        DlsSpec(limit_power=3)
    with pytest.raises(ConfigError, match="limit_activation"):
        DlsSpec(limit_activation=1.0)
    with pytest.raises(ConfigError, match="stiffness_estimate"):
        HybridServoSpec(stiffness_estimate=0.0)
    with pytest.raises(ConfigError, match="position_gain"):
        HybridServoSpec(position_gain=-1.0)
