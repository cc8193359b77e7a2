"""The simulated world of the LPS drawing cell: the miscalibrated arm, the moving palette, the
pen's contact, and the sensors, stepped at the servo rate.

Frames (design.md): B robot base, W the plotter's frame, P the palette (the task's frame), R
the palette's reflector triangle, S the LPS head, T the tool (pen) tip.

    X_BP(t) = X_BW · X_WP(t),   the LPS sees X_SR = X_SB · X_BP · X_PR and p_S = X_SB · p_BT

Every tick the world takes the servo's torque, adds the contact's reaction through the *true*
arm's Jacobian (τ_ext = J_trueᵀ·F_B: the paper pushes the pen back, friction drags it), steps
the plant, and samples the sensors at the new instant: the force sensor every tick of its rate,
the LPS (tip and palette together) every tick of its. Samples are released to the controller
when they arrive (stamp + latency). The controller reads encoders and samples, never the truth;
the world keeps the truth for the report.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from cellctl.control.arm_loop import ArmLoop, ArmLoopConfig
from cellctl.errors import ConfigError
from cellctl.geometry import Array, inverse, rot_z, transform
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.robots import Arm
from cellctl.sensors.contact import ContactSpec, PenContact
from cellctl.sensors.force import ForceSample, ForceSensorSpec, SimulatedForceSensor
from cellctl.sensors.hybrid import HybridSample, hybrid_sample
from cellctl.sensors.lps import LpsSpec, SimulatedLps
from cellctl.sensors.tip_lps import SimulatedTipLps, TipLpsSpec, TipSample
from cellctl.sensors.tracker import TrackerSample
from cellctl.study.lps_drawing_truth import Miscalibration, TruthArm

X_BW_DEFAULT = transform(np.eye(3), [0.38, 0.0, 0.05])  # [m] as cells/fixtureless.toml
# The LPS head beside and above the cell, looking down at it, turned about its vertical: its
# axes line up with nothing the robot knows.
X_BS_DEFAULT = transform(rot_z(math.radians(35.0)), [0.30, -0.45, 0.60])  # [m]
X_RP_DEFAULT = transform(np.eye(3), [-0.03, -0.02, -0.005])  # [m] as the fixtureless cell


@dataclass(frozen=True)
class WorldSpec:
    """The simulated cell's truth and its instruments."""

    motion: PaletteMotion = field(
        default_factory=lambda: PaletteMotion(
            kind="arc", speed=0.05, extent=0.04, turn_rate=0.5, turn_amplitude=math.radians(15)
        )
    )
    X_BW: Array = field(default_factory=X_BW_DEFAULT.copy)  # [m]
    X_BS: Array = field(default_factory=X_BS_DEFAULT.copy)  # [m] unknown to the sensor servo
    X_RP: Array = field(default_factory=X_RP_DEFAULT.copy)  # [m] known: it is built so
    miscalibration: Miscalibration = field(default_factory=Miscalibration)
    contact: ContactSpec = field(default_factory=ContactSpec)
    tip_lps: TipLpsSpec = field(default_factory=TipLpsSpec)
    palette_lps: LpsSpec = field(default_factory=lambda: LpsSpec(rate_hz=200.0, seed=4))
    force: ForceSensorSpec = field(default_factory=ForceSensorSpec)
    loop: ArmLoopConfig = field(default_factory=ArmLoopConfig)

    def __post_init__(self) -> None:
        if abs(self.tip_lps.rate_hz - self.palette_lps.rate_hz) > 1e-9:
            raise ConfigError(
                f"the tip LPS ({self.tip_lps.rate_hz} Hz) and the palette LPS "
                f"({self.palette_lps.rate_hz} Hz) are one head: give them one rate"
            )
        if abs(self.tip_lps.latency_s - self.palette_lps.latency_s) > 1e-12:
            raise ConfigError("the tip LPS and the palette LPS are one head: give them one latency")
        for name, rate in (("lps", self.tip_lps.rate_hz), ("force", self.force.rate_hz)):
            ticks = self.loop.rate_hz / rate
            if abs(ticks - round(ticks)) > 1e-9 or round(ticks) < 1:
                raise ConfigError(
                    f"the {name} rate {rate} Hz must divide the servo rate {self.loop.rate_hz} Hz"
                )


class TruthTick(NamedTuple):
    t: float  # [s] after the step
    q: Array  # (5,) [rad] true joint angles (encoder frame)
    p_P: Array  # (3,) [m] the true pen tip in the true palette frame
    normal_force: float  # [N] the true contact force


class World:
    """The plant (the model's dynamics, the truth's kinematics), contact and sensors."""

    def __init__(self, arm: Arm, spec: WorldSpec, q0: Array) -> None:
        self.spec = spec
        self.arm = arm
        self.truth = TruthArm(arm.geometry, spec.miscalibration)
        self.loop = ArmLoop(arm, q0, spec.loop)  # its plant and servo; the stream is optional
        self.plant, self.servo = self.loop.plant, self.loop.servo
        self.dt = self.plant.dt  # [s]
        self.contact = PenContact(spec.contact)
        self.tip_lps = SimulatedTipLps(spec.tip_lps)
        self.palette_lps = SimulatedLps(spec.palette_lps)
        self.force_sensor = SimulatedForceSensor(spec.force)
        self._lps_every = round(spec.loop.rate_hz / spec.tip_lps.rate_hz)
        self._force_every = round(spec.loop.rate_hz / spec.force.rate_hz)
        self.X_SB = inverse(spec.X_BS)
        self.X_PR = inverse(spec.X_RP)
        self.ticks = 0
        self.t = 0.0
        self._pending: deque[tuple[TrackerSample, TipSample]] = deque()
        # Force samples back to the oldest LPS stamp not yet released: its latency, a period
        # and a margin (a fixed 64 samples had held only 64 ms at 1 kHz).
        keep_s = spec.tip_lps.latency_s + 2.0 / spec.tip_lps.rate_hz
        self._forces: deque[ForceSample] = deque(maxlen=math.ceil(keep_s * spec.force.rate_hz) + 8)
        self._F_B = np.zeros(3)
        self._p_P_prev: Array | None = None
        self.normal_force = 0.0
        self._sample(0.0)

    def X_BP(self, t: float) -> Array:
        """The palette's true pose at t [s]."""
        return self.spec.X_BW @ self.spec.motion.X_WP(t)

    def encoders(self) -> Array:
        return self.plant.encoders()

    def step(self, tau: Array) -> TruthTick:
        """One servo tick under the servo's torque (5,) [N·m]; returns the truth after it."""
        q = self.plant.q
        tau_ext = self.truth.jacobian(q).T @ self._F_B
        self.plant.step(tau + tau_ext)
        self.ticks += 1
        self.t = self.ticks * self.dt
        return self._sample(self.t)

    def _sample(self, t: float) -> TruthTick:
        q = self.plant.q
        X_BT = self.truth.X_BT(q)
        X_PB = inverse(self.X_BP(t))
        p_P = X_PB[:3, :3] @ X_BT[:3, 3] + X_PB[:3, 3]
        # Relative velocity in P by a backward difference: it carries the palette's own motion.
        v_P = np.zeros(3) if self._p_P_prev is None else (p_P - self._p_P_prev) / self.dt
        self._p_P_prev = p_P
        contact = self.contact.force(p_P, v_P)
        self._F_B = X_PB[:3, :3].T @ contact.F_P
        self.normal_force = contact.normal
        if self.ticks % self._force_every == 0:
            self._forces.append(self.force_sensor.measure(t, self._F_B, X_BT[:3, 2]))
        if self.ticks % self._lps_every == 0:
            p_S = self.X_SB[:3, :3] @ X_BT[:3, 3] + self.X_SB[:3, 3]
            X_SR = self.X_SB @ self.X_BP(t) @ self.X_PR
            palette = self.palette_lps.measure(t, X_SR)
            if palette is not None:
                self._pending.append((palette, self.tip_lps.measure(t, p_S)))
        return TruthTick(t, q, p_P, contact.normal)

    def arrived(self) -> list[HybridSample]:
        """The LPS samples that have reached the controller by now, each with its force."""
        out = []
        while self._pending and self._pending[0][0].available <= self.t + 1e-12:
            palette, tip = self._pending.popleft()
            force = self._latest_force(palette.stamp)
            out.append(hybrid_sample(tip, palette, self.spec.X_RP, force))
        return out

    def _latest_force(self, stamp: float) -> ForceSample:
        for sample in reversed(self._forces):
            if sample.stamp <= stamp + 1e-12:
                return sample
        raise ConfigError(
            f"no force sample at or before the LPS stamp {stamp:.4f} s among the "
            f"{len(self._forces)} kept ([lps] latency_s {self.spec.tip_lps.latency_s:g} s, "
            f"[force_sensor] rate_hz {self.spec.force.rate_hz:g})"
        )
