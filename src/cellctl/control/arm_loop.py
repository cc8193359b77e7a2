"""One simulated arm in lock-step: setpoint stream → PD joint servo → plant, one tick at a time.

This is the core a robot device wraps (it adds the bus); tests and the demo step it directly on
a virtual clock.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from cellctl.control.joint_servo import JointServo, PDGains, ServoOutput
from cellctl.dynamics.arm_plant import ArmPlant, PlantStep
from cellctl.effects import JointFrictionBank, effect_from_dict
from cellctl.geometry import Array
from cellctl.planning.setpoints import Setpoint, SetpointStream, StreamResult
from cellctl.robots import Arm


@dataclass(frozen=True)
class ArmLoopConfig:
    """How the simulated arm is run."""

    rate_hz: float = 1000.0  # [Hz] servo rate; the seed cell ran 10 kHz
    setpoint_rate_hz: float | None = (
        None  # [Hz] IK and ruckig rate, a divisor of rate_hz (None: same)
    )
    bandwidth_hz: float = 15.0  # [Hz] PD placement per joint
    damping: float = 1.0  # [-]
    friction: bool = True  # the plant has the robot file's joint friction
    friction_feedforward: bool = True  # the servo adds the same friction model at v_ref
    gravity_compensation: bool = True


class ArmTick(NamedTuple):
    setpoint: Setpoint
    servo: ServoOutput
    plant: PlantStep
    q_measured: Array  # (5,) [rad] encoder reading the servo used


def joint_friction(arm: Arm) -> JointFrictionBank:
    """The robot file's joint friction as one vectorized bank."""
    effects = [
        tuple(
            effect_from_dict(dict(e), f"{arm.description.source}: joint[{i}].friction")
            for e in j.friction
        )
        for i, j in enumerate(arm.description.joints)
    ]
    return JointFrictionBank(effects)


def _hermite_basis(substeps: int) -> tuple[Array, Array, Array]:
    """Cubic Hermite weights (substeps, 4) of q0, T·v0, q1, T·v1 at s = k/substeps, k = 1..substeps,
    for the position, its derivative (× T) and its second derivative (× T²)."""
    s = np.arange(1, substeps + 1) / substeps
    H = np.stack(
        [2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2], 1
    )
    D = np.stack([6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s], 1)
    E = np.stack([12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2], 1)
    return H, D, E


class ArmLoop:
    """Plant, servo and ruckig stream for one arm, starting at rest at q0."""

    def __init__(self, arm: Arm, q0: Array, config: ArmLoopConfig | None = None) -> None:
        self.arm = arm
        self.config = cfg = config or ArmLoopConfig()
        dt = 1.0 / cfg.rate_hz
        joints = arm.description.joints
        torque_limit = np.array([j.max_torque for j in joints])
        friction = joint_friction(arm)
        self.plant = ArmPlant(
            arm.model,
            dt=dt,
            torque_limit=torque_limit,
            encoder_resolution=np.array([j.encoder_resolution for j in joints]),
            friction=friction if cfg.friction else None,
            q0=q0,
        )
        self.servo = JointServo(
            arm.model,
            PDGains.from_bandwidth(arm.model, q0, cfg.bandwidth_hz, cfg.damping),
            dt=dt,
            torque_limit=torque_limit,
            gravity_compensation=cfg.gravity_compensation,
            friction_feedforward=friction if cfg.friction_feedforward else None,
            position_limits=(arm.lower, arm.upper),
            velocity_limit=np.array([j.max_velocity for j in joints]),
        )
        setpoint_rate = cfg.setpoint_rate_hz or cfg.rate_hz
        substeps = cfg.rate_hz / setpoint_rate
        if substeps < 1 or abs(substeps - round(substeps)) > 1e-9:
            raise ValueError(
                f"setpoint_rate_hz {setpoint_rate} must divide the servo rate {cfg.rate_hz} Hz"
            )
        self.substeps = round(substeps)
        self._hermite = _hermite_basis(self.substeps)
        self.dt = 1.0 / setpoint_rate  # [s] one tick() call
        q_start = np.array(q0, dtype=float)
        self._last = Setpoint(
            q_start, np.zeros_like(q_start), np.zeros_like(q_start), StreamResult.FINISHED
        )
        self.stream = SetpointStream(
            q0,
            dt=self.dt,
            max_velocity=np.array([j.max_velocity for j in joints]),
            max_acceleration=np.array([j.max_acceleration for j in joints]),
            max_jerk=np.array([j.max_jerk for j in joints]),
        )

    def tick(
        self, target_q: Array, target_v: Array | None = None, target_a: Array | None = None
    ) -> ArmTick:
        """One setpoint period towards the joint target (5,) [rad], [rad/s], [rad/s²].

        With a setpoint rate below the servo rate, the servo runs `substeps` ticks in it on a
        cubic Hermite between the last setpoint and the new one (position and velocity
        continuous): the seed's 10 kHz servo without paying for IK and ruckig 10 000 times a
        second. The returned tick is the last servo tick's.
        """
        return self._servo(self.stream.update(target_q, target_v, target_a))

    def tick_stop(self) -> ArmTick:
        """One setpoint period of a controlled stop: the fastest jerk-limited deceleration to
        rest within the joint limits, then holding where it came to rest (`result` FINISHED
        once at rest)."""
        return self._servo(self.stream.stop())

    def _servo(self, setpoint: Setpoint) -> ArmTick:
        if self.substeps == 1:
            q_measured = self.plant.encoders()
            servo = self.servo.update(q_measured, setpoint.q, setpoint.v, setpoint.a)
            return ArmTick(setpoint, servo, self.plant.step(servo.tau), q_measured)
        T = self.dt
        ends = np.stack([self._last.q, T * self._last.v, setpoint.q, T * setpoint.v])  # (4, n)
        H, D, E = self._hermite
        q_refs, v_refs, a_refs = H @ ends, (D @ ends) / T, (E @ ends) / (T * T)
        for q_ref, v_ref, a_ref in zip(q_refs, v_refs, a_refs, strict=True):
            q_measured = self.plant.encoders()
            servo = self.servo.update(q_measured, q_ref, v_ref, a_ref)
            plant = self.plant.step(servo.tau)
        self._last = setpoint
        return ArmTick(setpoint, servo, plant, q_measured)
