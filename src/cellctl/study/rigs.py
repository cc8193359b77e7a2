"""The rigs the friction-compensation study runs on: the paper's DC-motor bench and the CRS waist.

A `Rig` is everything a step-response experiment needs: the true axis, the amplifier and the
encoder between the servo and it, the servo's gains and rate, the step, and the paper's hand
choices (the dither and a deliberately imperfect compensator) that the tuner has to beat.

Where the DC-motor numbers come from (seed 002, the dither paper, section 4):

- inertia 0.0011 kg·m², the friction of its equation 2 (see cellctl.dynamics.dc_motor), a 20°
  step, a 1 ms servo, dither at the maximum static friction 1.5 N·m and 100 Hz: the paper's.
- PD gains: the paper prints "2 and 0.2" without units. Kd = 0.2 N·m·s/rad suits the motor at
  1 ms (Kd·dt/J = 0.18; with the amplifier the loop keeps a 47° phase margin). Kp = 2 N·m/rad
  does not: the 20° step then commands 2 × 0.349 = 0.70 N·m against a 1.5 N·m breakaway and the
  motor never moves (`PAPER_GAINS`; the study runs it). Read as N·m per degree the gains are
  unstable at 1 ms (Kd·dt/J = 10). The bench keeps Kd = 0.2 and takes Kp = 10 N·m/rad, about the
  critical damping of that Kd (Kd²/4J = 9.1; ζ = 0.95): the step commands 3.5 N·m, and the loop
  keeps a 33° phase margin with the amplifier (Kp = 20 leaves 20°).
- amplifier: the paper does not model one in simulation; its experiment stopped responding to
  dither above 120 Hz, "the bandwidth of the servo system". The bench's amplifier is a
  second-order Butterworth low-pass, 3 dB down at 120 Hz, with a 3 N·m peak command (2 × the
  breakaway).
- encoder: the paper's bench read a precision potentiometer; the simulation had no quantization.
  The bench's encoder has 2²⁰ counts/rev (6 µrad, 0.0017 % of the step), fine enough not to set
  the errors the table compares.
- the compensator: a Coulomb + Stribeck model (the paper's equation 3) that "deliberately
  differs" from the truth; the paper gives no numbers, so `HAND_COMPENSATOR_DC` is ours:
  fs 1.2 (true 1.5), fc 1.0 (0.8), vs 0.5 rad/s (2), Gaussian (exponential) decay, b 0.02 (0.01).

The CRS waist: joint 1 of robots/crs-a255.toml at a mid pose (the other joints held), its
inertia the mass-matrix diagonal there (armature included), its friction the robot file's
(estimates), its encoder 1000 counts × 72:1, its gains those ArmLoop places (15 Hz, ζ = 1), its
drive the same 120 Hz amplifier (the paper measured that bandwidth on this robot) limited at the
file's 19.2 N·m.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from cellctl.control.friction_compensation import ModelCompensator
from cellctl.dynamics.dc_motor import Encoder, ServoAmplifier, dc_motor_model
from cellctl.effects import AxisModel, Viscous, effect_from_dict
from cellctl.errors import ConfigError

PAPER_GAINS = (2.0, 0.2)  # (Kp [N·m/rad], Kd [N·m·s/rad]) as the paper prints them
WAIST_POSE = (0.0, -0.8, 1.1, -0.5, 0.2)  # [rad] the arm's pose for the waist rig

HAND_COMPENSATOR_DC = ModelCompensator.coulomb_stribeck(fc=1.0, fs=1.2, vs=0.5, delta=2.0, b=0.02)


@dataclass(frozen=True)
class Rig:
    """One axis under a PD servo, stepped; the study's unit of experiment."""

    name: str
    truth: AxisModel  # the plant's true axis (input: torque [N·m])
    amplifier: ServoAmplifier
    encoder: Encoder
    kp: float  # [N·m/rad]
    kd: float  # [N·m·s/rad]
    hand_dither: tuple[float, float]  # (amplitude [N·m], frequency [Hz]), the paper's choice
    hand_compensator: ModelCompensator  # deliberately not the truth
    given: AxisModel  # what the identification starts from (the truth's friction unknown)
    dt: float = 1e-3  # [s] servo period
    substeps: int = 10  # plant steps per servo period
    step: float = math.radians(20.0)  # [rad]
    seconds: float = 1.0  # [s] length of one step response
    settle: float = 0.2  # [s] the window at the end where the steady-state error is measured
    velocity_cutoff_hz: float = 150.0  # [Hz] the servo's velocity filter (JointServo's default)
    q0: float = 0.0  # [rad] where the axis starts, at rest

    @property
    def breakaway(self) -> float:
        """The true maximum static friction [N·m] (pushing in +q at q0)."""
        return float(self.truth.breakaway(self.q0, 1.0))

    def with_gains(self, kp: float, kd: float) -> Rig:
        return replace(self, kp=kp, kd=kd)

    def with_amplifier(self, amplifier: ServoAmplifier) -> Rig:
        return replace(self, amplifier=amplifier)


def dc_motor_rig() -> Rig:
    """The dither paper's DC-motor bench (see the module docstring for every number)."""
    truth = dc_motor_model()
    return Rig(
        name="dc-motor",
        truth=truth,
        amplifier=ServoAmplifier(bandwidth_hz=120.0, order=2, torque_limit=3.0),
        encoder=Encoder(2**20),
        kp=10.0,
        kd=0.2,
        hand_dither=(1.5, 100.0),
        hand_compensator=HAND_COMPENSATOR_DC,
        given=truth.with_effects([Viscous(b=0.01)]).replace(name="dc-motor, viscous only"),
    )


def crs_waist_rig() -> Rig:
    """The CRS A255 waist as one axis (pinocchio is imported here, not at module import)."""
    import pinocchio as pin

    from cellctl.control.joint_servo import PDGains
    from cellctl.robots import load_arm

    arm = load_arm("crs-a255")
    waist = arm.description.joints[0]
    q = np.array(WAIST_POSE)
    inertia = float(pin.crba(arm.model, arm.model.createData(), q)[0, 0])
    gains = PDGains.from_bandwidth(arm.model, q)
    where = f"{arm.description.source}: joint[0].friction"
    friction = tuple(effect_from_dict(dict(e), where) for e in waist.friction)
    truth = AxisModel(
        name="crs-a255 waist",
        input="u",
        coordinate="q",
        inertia=inertia,
        gain=1.0,
        effects=friction,
    )
    viscous = [e for e in friction if isinstance(e, Viscous)]
    fs = float(truth.breakaway(0.0, 1.0))  # [N·m] static
    kinetic = float(truth.at_rest_friction(0.0, 1.0))  # [N·m] once slipping, v → 0⁺
    return Rig(
        name="crs-waist",
        truth=truth,
        amplifier=ServoAmplifier(bandwidth_hz=120.0, order=2, torque_limit=waist.max_torque),
        encoder=Encoder(round(waist.encoder_counts * waist.gear_ratio)),
        kp=float(gains.kp[0]),
        kd=float(gains.kd[0]),
        hand_dither=(fs, 100.0),
        # Deliberately off like the bench's: static 80 %, kinetic 125 % (a curve that rises with
        # speed where the Coulomb truth is flat), half the viscous friction.
        hand_compensator=ModelCompensator.coulomb_stribeck(
            fc=1.25 * kinetic,
            fs=0.8 * fs,
            vs=0.05,
            delta=2.0,
            b=0.5 * (viscous[0].b if viscous else 0.0),
        ),
        given=truth.with_effects(viscous).replace(name="crs waist, viscous only"),
        substeps=5,
        q0=float(q[0]),
    )


RIGS: dict[str, Callable[[], Rig]] = {"dc-motor": dc_motor_rig, "crs-waist": crs_waist_rig}


def load_rig(name: str) -> Rig:
    """A rig by name (the valid names listed on error)."""
    if name not in RIGS:
        raise ConfigError(f"unknown rig {name!r} (valid: {', '.join(RIGS)})")
    return RIGS[name]()
