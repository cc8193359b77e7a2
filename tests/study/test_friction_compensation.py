"""Dither and the model compensator as options of JointServo: off changes nothing, on adds
exactly their torque, they act on the joints they are given (the CRS waist), and the study's
batch servo is JointServo's law."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from cellctl.control.friction_compensation import Dither, FrictionCompensation, ModelCompensator
from cellctl.control.joint_servo import JointServo, PDGains
from cellctl.dynamics.dc_motor import BenchAxis
from cellctl.effects import Coulomb, Stribeck, Viscous
from cellctl.errors import ConfigError
from cellctl.robots import load_arm
from cellctl.study import dc_motor_rig, step_responses
from cellctl.study.rigs import WAIST_POSE

HAND = ModelCompensator.coulomb_stribeck(fc=1.0, fs=1.2, vs=0.5, delta=2.0, b=0.02)


def test_dither_is_a_sampled_sine_broadcast_over_the_joints() -> None:
    d = Dither([1.5, 0.0, 0.3], [100.0, 50.0, 1000.0], [0.0, 1.0, 0.5])
    t = 0.0123
    out = d.torque(t, np.zeros(3), np.zeros(3), np.zeros(3))
    expected = [
        1.5 * math.sin(2 * math.pi * 100 * t),
        0.0,
        0.3 * math.sin(2 * math.pi * 1000 * t + 0.5),
    ]
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)
    # 1000 Hz sampled at 1 kHz is the constant A·sin φ: the servo cannot make it
    samples = [
        Dither(0.3, 1000.0, 0.5).torque(k * 1e-3, 0.0, 0.0, np.zeros(1))[0] for k in range(5)
    ]
    np.testing.assert_allclose(samples, 0.3 * math.sin(0.5), rtol=0, atol=1e-9)
    with pytest.raises(ConfigError, match="≥ 0"):
        Dither(-1.0, 10.0)
    with pytest.raises(ConfigError, match="finite"):
        Dither(1.0, math.nan)


def test_the_compensator_cancels_the_model_moving_and_balances_the_push_at_rest() -> None:
    v = np.array([0.5, -2.0, 0.0, 0.0, 0.01])
    fb = np.array([0.3, 0.3, 0.7, -2.0, 0.4])
    out = HAND.torque(0.0, np.zeros(5), v, fb)
    model = Stribeck(fc=1.0, fs=1.2, vs=0.5, delta=2.0).torque(0.0, v[:2]) + 0.02 * v[:2]
    np.testing.assert_allclose(out[:2], model, rtol=0, atol=1e-12)  # moving: the model
    # at rest (|v̂| ≤ 0.02): the push itself, up to the model's breakaway 1.2
    np.testing.assert_allclose(out[2:], [0.7, -1.2, 0.4], rtol=0, atol=1e-12)
    masked = HAND.with_scale([1, 0, 1, 0, 1]).torque(0.0, np.zeros(5), v, fb)
    np.testing.assert_array_equal(masked, out * [1, 0, 1, 0, 1])
    with pytest.raises(ConfigError, match="only friction kinds"):
        from cellctl.effects import Gravity

        ModelCompensator([Gravity(mgl=1.0)])


def test_the_compensator_from_an_identified_model_file(tmp_path: object) -> None:
    from pathlib import Path

    from cellctl.effects import load_axis_model

    path = Path(str(tmp_path)) / "fixed.toml"
    rig = dc_motor_rig()
    rig.truth.with_effects([Coulomb(fc=0.8, fs=1.5), Viscous(b=0.01)]).save(path)
    comp = ModelCompensator.from_axis_model(load_axis_model(path))
    out = comp.torque(0.0, np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 2.0]))
    np.testing.assert_allclose(out, [0.81, 1.0, 1.5], rtol=0, atol=1e-12)
    with pytest.raises(ConfigError, match="no friction"):
        ModelCompensator.from_axis_model(rig.truth.with_effects([]))


def _arm_servo(compensation: FrictionCompensation | None) -> tuple[JointServo, np.ndarray]:
    arm = load_arm("crs-a255")
    q0 = np.array(WAIST_POSE)
    servo = JointServo(
        arm.model,
        PDGains.from_bandwidth(arm.model, q0),
        dt=1e-3,
        torque_limit=np.full(5, 1e3),
        compensation=compensation,
    )
    return servo, q0


def _drive(servo: JointServo, q0: np.ndarray, ticks: int = 60) -> np.ndarray:
    """Servo outputs (ticks, 5) for a fixed sequence of encoder readings (open loop)."""
    rng = np.random.default_rng(3)
    q_ref = q0 + np.array([0.35, 0.0, 0.0, 0.0, 0.0])
    taus = []
    for k in range(ticks):
        q = q0 + 1e-3 * k * np.array([1.0, 0.2, 0.0, 0.0, 0.0]) + 1e-5 * rng.standard_normal(5)
        taus.append(servo.update(q, q_ref, np.zeros(5)).tau_unlimited.copy())
    return np.array(taus)


def test_the_servo_hook_off_or_zero_changes_nothing() -> None:
    base = _drive(*_arm_servo(None))
    zero = FrictionCompensation(Dither(0.0, 100.0), HAND.with_scale(0.0))
    np.testing.assert_array_equal(_drive(*_arm_servo(zero)), base)


def test_dither_and_compensator_on_the_crs_waist_add_exactly_their_torque() -> None:
    base = _drive(*_arm_servo(None))
    mask = np.array([1.0, 0, 0, 0, 0])
    dither = Dither(0.6 * mask, 100.0, 0.25)
    servo, q0 = _arm_servo(FrictionCompensation(dither))
    with_dither = _drive(servo, q0)
    t = np.arange(len(base)) * 1e-3
    np.testing.assert_allclose(
        with_dither[:, 0] - base[:, 0], 0.6 * np.sin(2 * math.pi * 100 * t + 0.25), atol=1e-9
    )
    np.testing.assert_array_equal(with_dither[:, 1:], base[:, 1:])
    servo.reset()  # the dither's clock restarts with the servo
    np.testing.assert_allclose(_drive(servo, q0), with_dither, rtol=0, atol=1e-12)
    comp = ModelCompensator([Coulomb(fc=0.45, fs=0.6)], scale=mask)
    with_comp = _drive(*_arm_servo(FrictionCompensation(compensator=comp)))
    added = with_comp[:, 0] - base[:, 0]
    # The waist moves 1 mrad/tick ≈ 1 rad/s: moving, the compensator adds fc in +q
    assert np.allclose(added[10:], 0.45, atol=1e-9)
    np.testing.assert_array_equal(with_comp[:, 1:], base[:, 1:])


def _one_joint_model(inertia: float) -> pin.Model:
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "motor")
    body = pin.Inertia(1.0, np.zeros(3), np.diag([1e-6, 1e-6, inertia]))
    model.appendBodyToJoint(joint, body, pin.SE3.Identity())
    return model


@pytest.mark.parametrize("options", ["none", "dither", "both"])
def test_the_study_bench_runs_joint_servos_law(options: str) -> None:
    rig = dc_motor_rig()
    comp = {
        "none": None,
        "dither": FrictionCompensation(Dither(1.5, 100.0, 0.4)),
        "both": FrictionCompensation(Dither(1.5, 100.0, 0.4), HAND),
    }[options]
    servo = JointServo(
        _one_joint_model(rig.truth.inertia),
        PDGains(kp=np.array([rig.kp]), kd=np.array([rig.kd])),
        dt=rig.dt,
        torque_limit=np.array([rig.amplifier.torque_limit]),
        gravity_compensation=False,
        compensation=comp,
    )
    axis = BenchAxis(rig.truth, rig.amplifier, rig.encoder, dt=rig.dt, substeps=rig.substeps)
    n = 300
    reading = axis.reset(0.0)
    q_servo = np.empty(n)
    for k in range(n):
        out = servo.update(np.array([reading]), np.array([rig.step]), np.zeros(1))
        reading = axis.step(float(out.tau[0]))
        q_servo[k] = axis.plant.state.q
    batch = step_responses(dataclasses.replace(rig, seconds=n * rig.dt), comp, 1, keep=True)
    assert np.ptp(q_servo) > 0.1
    np.testing.assert_allclose(batch.q[:, 0], q_servo, rtol=0, atol=1e-9)
