"""JointServo on the simulated arm: step responses, the friction dead band, gravity compensation,
friction feedforward on a sine, at 1 kHz and at the seed cell's 10 kHz."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
import pytest

from cellctl.control.arm_loop import ArmLoop, ArmLoopConfig, joint_friction
from cellctl.control.joint_servo import JointServo, PDGains
from cellctl.dynamics.arm_plant import ArmPlant
from cellctl.robots import Arm

ELBOW = 2
Q_SINE = np.array([0.0, -1.0, 1.2, -0.2, 0.0])  # [rad] start of the sine trajectories


class StepRun(NamedTuple):
    t: np.ndarray  # (N,) [s]
    q: np.ndarray  # (N, 5) [rad] true joint angles
    v: np.ndarray  # (N, 5) [rad/s]
    q_ref: np.ndarray  # (5,) [rad]
    saturated_ticks: int
    kp: np.ndarray  # (5,) [N·m/rad]

    @property
    def error(self) -> np.ndarray:
        return self.q_ref - self.q


def hold_run(
    arm: Arm,
    torque_limit: np.ndarray,
    encoder_resolution: np.ndarray,
    q0: np.ndarray,
    q_ref: np.ndarray,
    *,
    seconds: float = 1.0,
    rate_hz: float = 1000.0,
    friction: bool = False,
    gravity_compensation: bool = True,
) -> StepRun:
    """Plant and servo alone (no ruckig): the arm at rest at q0, a constant reference q_ref."""
    dt = 1.0 / rate_hz
    plant = ArmPlant(
        arm.model,
        dt=dt,
        torque_limit=torque_limit,
        encoder_resolution=encoder_resolution,
        friction=joint_friction(arm) if friction else None,
        q0=q0,
    )
    gains = PDGains.from_bandwidth(arm.model, q0)
    servo = JointServo(
        arm.model,
        gains,
        dt=dt,
        torque_limit=torque_limit,
        gravity_compensation=gravity_compensation,
    )
    n = round(seconds * rate_hz)
    q, v = np.empty((n, 5)), np.empty((n, 5))
    saturated = 0
    zero = np.zeros(5)
    for k in range(n):
        out = servo.update(plant.encoders(), q_ref, zero)
        step = plant.step(out.tau)
        q[k], v[k] = step.q, step.v
        saturated += bool(out.saturated.any())
    return StepRun(np.arange(1, n + 1) * dt, q, v, q_ref, saturated, gains.kp)


def step_run(
    arm: Arm,
    torque_limit: np.ndarray,
    encoder_resolution: np.ndarray,
    q0: np.ndarray,
    *,
    joint: int,
    size: float,
    **kw: Any,
) -> StepRun:
    q_ref = q0.copy()
    q_ref[joint] += size
    return hold_run(arm, torque_limit, encoder_resolution, q0, q_ref, **kw)


def overshoot(run: StepRun, joint: int, size: float) -> float:
    """Peak travel past the reference, as a fraction of the step."""
    q0 = run.q_ref[joint] - size
    return float(np.max((run.q[:, joint] - q0) / size) - 1.0)


# --- step responses, friction off ---------------------------------------------------------------


def test_elbow_step_settles_without_overshoot(
    arm: Arm, torque_limit: np.ndarray, encoder_resolution: np.ndarray, mid_pose: np.ndarray
) -> None:
    """0.05 rad on the elbow at 1 kHz, critically damped at 15 Hz: fast, no real overshoot, and
    at rest within two encoder counts (there is no integral: a count is the floor)."""
    size = 0.05
    run = step_run(arm, torque_limit, encoder_resolution, mid_pose, joint=ELBOW, size=size)
    assert overshoot(run, ELBOW, size) < 0.20
    # ζ = 1, ω = 2π·15: 90 % of the step in ≈ 3.9/ω = 41 ms; allow 100 ms.
    assert abs(run.error[run.t >= 0.1][0, ELBOW]) < 0.1 * size
    late = run.t >= 0.5
    assert np.max(np.abs(run.error[late])) < 1e-3
    assert np.all(np.abs(run.error[late]) <= 2 * encoder_resolution)


@pytest.mark.parametrize("joint", range(5))
def test_small_step_on_each_joint_is_linear_and_settles(
    arm: Arm,
    torque_limit: np.ndarray,
    encoder_resolution: np.ndarray,
    mid_pose: np.ndarray,
    joint: int,
) -> None:
    """A 0.01 rad step stays within every drive's torque, overshoots < 20 %, settles to the
    encoder's resolution."""
    size = 0.01
    run = step_run(arm, torque_limit, encoder_resolution, mid_pose, joint=joint, size=size)
    assert run.saturated_ticks == 0
    assert overshoot(run, joint, size) < 0.20
    assert abs(run.error[run.t >= 0.1][0, joint]) < 0.1 * size
    late = run.t >= 0.5
    assert np.all(np.abs(run.error[late]) <= 2 * encoder_resolution)
    if joint < 4:  # tool roll: one count is 0.785 mrad, two are more than 1e-3
        assert np.max(np.abs(run.error[late, joint])) < 1e-3


def test_step_response_runs_at_10_khz(
    arm: Arm, torque_limit: np.ndarray, encoder_resolution: np.ndarray, mid_pose: np.ndarray
) -> None:
    size = 0.01
    run = step_run(
        arm,
        torque_limit,
        encoder_resolution,
        mid_pose,
        joint=ELBOW,
        size=size,
        seconds=0.5,
        rate_hz=1e4,
    )
    assert run.saturated_ticks == 0
    assert overshoot(run, ELBOW, size) < 0.20
    assert np.all(np.abs(run.error[run.t >= 0.3]) <= 2 * encoder_resolution)


# --- steady state: friction dead band, gravity compensation -------------------------------------


def test_friction_leaves_a_dead_band_the_pd_cannot_close(
    arm: Arm,
    torque_limit: np.ndarray,
    encoder_resolution: np.ndarray,
    robot_file: dict,
    mid_pose: np.ndarray,
) -> None:
    """With joint friction and no integral, the elbow stops where Kp·e no longer beats the
    breakaway: |e| ≤ fs/Kp, stuck (v = 0), and well off the frictionless result."""
    size = 0.05
    fs = next(e["fs"] for e in robot_file["joint"][ELBOW]["friction"] if e["kind"] == "coulomb")
    stuck = step_run(
        arm, torque_limit, encoder_resolution, mid_pose, joint=ELBOW, size=size, friction=True
    )
    free = step_run(arm, torque_limit, encoder_resolution, mid_pose, joint=ELBOW, size=size)
    kp = stuck.kp[ELBOW]
    e_stuck = abs(stuck.error[-1, ELBOW])
    late = stuck.t >= 0.7
    assert np.all(stuck.v[late, ELBOW] == 0.0)
    assert np.all(stuck.q[late, ELBOW] == stuck.q[-1, ELBOW])
    assert e_stuck <= fs / kp + 2 * encoder_resolution[ELBOW]
    assert e_stuck > 3 * abs(free.error[-1, ELBOW])
    assert e_stuck > 2 * encoder_resolution[ELBOW]  # a real dead band, not quantization


def test_without_gravity_compensation_the_pd_sags_by_g_over_kp(
    arm: Arm, torque_limit: np.ndarray, encoder_resolution: np.ndarray, mid_pose: np.ndarray
) -> None:
    """Holding a pose without g(q): the static error is g(q)/Kp on the loaded joints (a few mrad);
    with compensation it is down to encoder counts."""
    on = hold_run(arm, torque_limit, encoder_resolution, mid_pose, mid_pose)
    off = hold_run(
        arm, torque_limit, encoder_resolution, mid_pose, mid_pose, gravity_compensation=False
    )
    late = on.t >= 0.7
    assert np.all(np.abs(on.error[late]) <= 2 * encoder_resolution)
    # Frictionless, a quantized PD hunts within a count around its equilibrium: average it.
    assert np.all(np.ptp(off.error[late], axis=0) <= 2 * encoder_resolution)
    q_rest = off.q[late].mean(axis=0)
    g = pin.computeGeneralizedGravity(arm.model, arm.model.createData(), q_rest)
    e_expected = g / off.kp  # Kp·(q_ref − q̂) = g(q) at rest
    e_rest = off.error[late].mean(axis=0)
    assert np.all(np.abs(e_rest - e_expected) <= 2 * encoder_resolution), (e_rest, e_expected)
    loaded = [1, 2, 3]  # shoulder, elbow and wrist carry the arm in this pose
    assert np.all(np.abs(e_rest[loaded]) > 2e-3)
    assert np.all(np.abs(e_rest[loaded]) > 10 * np.max(np.abs(on.error[late][:, loaded]), axis=0))


# --- friction feedforward on a sine, through the whole loop -------------------------------------


def sine_target(t: float, amplitude: np.ndarray, f_hz: float) -> tuple[np.ndarray, ...]:
    """q = q0 + A·(1 − cos ωt)²/4 and its exact q̇, q̈: a sine that starts at rest with zero
    acceleration (so ruckig starts on it) and reverses every half period."""
    w = 2.0 * math.pi * f_hz
    c, s = math.cos(w * t), math.sin(w * t)
    u = 1.0 - c
    return (
        Q_SINE + amplitude * u * u / 4.0,
        amplitude * u * w * s / 2.0,
        amplitude * w * w * (s * s + u * c) / 2.0,
    )


def servo_tracking_error(
    arm: Arm, config: ArmLoopConfig, seconds: float, amplitude: np.ndarray, f_hz: float
) -> tuple[np.ndarray, int]:
    """(q − q_setpoint) per tick (N, 5) [rad] on the sine, and the ticks that saturated.

    The setpoint stream does not depend on the plant, so every configuration sees the same
    reference and the difference is the servo's alone."""
    loop = ArmLoop(arm, Q_SINE, config)
    n = round(seconds * config.rate_hz)
    e = np.empty((n, 5))
    saturated = 0
    for k in range(n):
        tick = loop.tick(*sine_target((k + 1) * loop.dt, amplitude, f_hz))
        e[k] = tick.plant.q - tick.setpoint.q
        saturated += bool(tick.servo.saturated.any())
    return e, saturated


def rms(x: np.ndarray, axis: int | None = None) -> np.ndarray:
    return np.sqrt(np.mean(x**2, axis=axis))


@pytest.mark.parametrize(("rate_hz", "seconds"), [(1000.0, 2.0), (10_000.0, 0.5)])
def test_friction_feedforward_halves_the_tracking_error_on_a_sine(
    arm: Arm, rate_hz: float, seconds: float
) -> None:
    amplitude = np.array([0.1, 0.1, 0.1, 0.2, 0.4])  # [rad]
    f_hz = 0.5
    runs = {}
    for name, friction, ff in (
        ("ff", True, True),
        ("no_ff", True, False),
        ("frictionless", False, False),
    ):
        cfg = ArmLoopConfig(rate_hz=rate_hz, friction=friction, friction_feedforward=ff)
        e, saturated = servo_tracking_error(arm, cfg, seconds, amplitude, f_hz)
        assert np.all(np.isfinite(e))
        assert saturated == 0
        runs[name] = e
    # The tracking error, all joints together.
    assert rms(runs["ff"]) < 0.5 * rms(runs["no_ff"])
    # The friction-induced part of it, joint by joint: what friction adds to the frictionless
    # arm's error. The feedforward is the plant's own model, so it should cancel nearly all.
    by_friction_ff = rms(runs["ff"] - runs["frictionless"], axis=0)
    by_friction_no_ff = rms(runs["no_ff"] - runs["frictionless"], axis=0)
    assert np.all(by_friction_ff < 0.5 * by_friction_no_ff), by_friction_ff / by_friction_no_ff


def test_the_servo_clamps_its_reference_to_the_joint_range_and_speed(
    arm: Arm,
) -> None:
    lower, upper = arm.lower, arm.upper
    v_max = np.full(5, 0.5)
    kwargs: dict[str, Any] = dict(dt=1e-3, torque_limit=np.full(5, 1e6))
    gains = PDGains.from_bandwidth(arm.model, np.zeros(5), 15.0, 1.0)
    limited = JointServo(
        arm.model, gains, position_limits=(lower, upper), velocity_limit=v_max, **kwargs
    )
    free = JointServo(arm.model, gains, **kwargs)
    q = 0.5 * (lower + upper)
    q_ref, v_ref = upper + 0.3, np.full(5, 3.0)  # past the range and the speed
    out = limited.update(q, q_ref, v_ref)
    inside = free.update(q, upper, v_max)
    np.testing.assert_allclose(out.tau, inside.tau, rtol=1e-12)
    np.testing.assert_allclose(out.error, upper - q)
