"""The DC-motor friction bench as a cell device: the dither paper's motor (stick-slip friction,
a servo amplifier with a bandwidth limit, an encoder) under its PD servo, with the friction
study's options — dither and a model compensator — on the bus.

Input: `setpoint` (a one-joint JointState, `q` the target angle [rad]) from anyone in the cell.
Output: `joints` (measured q, commanded torque, the target) at `publish_hz`. The plant runs at the
rig's servo period in pace with the wall clock, exactly the study's rig
(`cellctl.study.rigs`), so a step over the bus ends where the study says it does.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from cellctl.bus.keys import key
from cellctl.bus.messages import JointState
from cellctl.bus.session import Bus, Publisher
from cellctl.devices.config import known_fields
from cellctl.devices.streams import JOINTS, SETPOINT
from cellctl.dynamics.dc_motor import BenchAxis
from cellctl.errors import ConfigError

RIGS = ("dc-motor", "crs-waist")


@dataclass(frozen=True, kw_only=True)
class DcMotorDeviceConfig:
    name: str = "dc-motor"
    rig: str = "dc-motor"  # the study's rig: its plant, amplifier, encoder and PD gains
    dither: tuple[float, float] = (0.0, 0.0)  # (amplitude [N·m], frequency [Hz]); 0: off
    compensator: bool = False  # the rig's (deliberately imperfect) model compensator
    publish_hz: float = 250.0  # [Hz] of the joints stream

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> DcMotorDeviceConfig:
        known_fields(cls, data, where)
        values = dict(data)
        if "dither" in values:
            dither = values["dither"]
            if not isinstance(dither, list | tuple) or len(dither) != 2:
                raise ConfigError(f"{where}.dither: {dither!r} is not [amplitude, frequency]")
            values["dither"] = (float(dither[0]), float(dither[1]))
        config = cls(**values)
        if config.rig not in RIGS:
            raise ConfigError(f"{where}.rig: {config.rig!r}; known: {', '.join(RIGS)}")
        if min(config.dither) < 0.0 or not config.publish_hz > 0.0:
            raise ConfigError(f"{where}: dither must be ≥ 0 and publish_hz > 0")
        return config


class DcMotorDevice:
    def __init__(self, config: DcMotorDeviceConfig) -> None:
        from cellctl.study.rigs import load_rig

        self.config = config
        self.name = config.name
        self.rig = rig = load_rig(config.rig)
        self.period = rig.dt
        self.axis = BenchAxis(
            rig.truth, rig.amplifier, rig.encoder, dt=rig.dt, substeps=rig.substeps
        )
        self._q = self.axis.reset(rig.q0)
        self._q_prev = self._q
        self._v = 0.0
        # the servo's velocity filter, as JointServo's: v̂ += α·((q − q_prev)/dt − v̂)
        self._alpha = rig.dt / (rig.dt + 1.0 / (2.0 * math.pi * rig.velocity_cutoff_hz))
        self.target = rig.q0
        self._targets: deque[float] = deque()
        self._publish_every = max(1, round(1.0 / (rig.dt * config.publish_hz)))
        self._steps = 0
        self._t0 = 0.0
        self._publisher: Publisher[JointState] | None = None

    def attach(self, bus: Bus, cell: str, now: float) -> None:
        self._publisher = bus.publisher(key(cell, self.name, JOINTS), JointState)
        bus.subscribe(f"cellctl/{cell}/*/{SETPOINT}", JointState, self._on_setpoint)
        self._t0 = now

    def _on_setpoint(self, message: JointState) -> None:
        if len(message.q) == 1:
            self._targets.append(message.q[0])

    def command(self, t: float) -> float:
        """The servo's torque command at time t [s] from the last reading."""
        rig, c = self.rig, self.config
        u = rig.kp * (self.target - self._q) - rig.kd * self._v
        if c.compensator:
            v = np.array([self._v])
            u += float(rig.hand_compensator.torque(t, np.array([self._q]), v, np.array([u]))[0])
        amplitude, frequency = c.dither
        if amplitude > 0.0:
            u += amplitude * math.sin(2.0 * math.pi * frequency * t)
        return u

    def update(self, now: float) -> None:
        assert self._publisher is not None
        while self._targets:
            self.target = self._targets.popleft()
        dt = self.period
        while self._t0 + (self._steps + 1) * dt <= now:  # keep pace with the clock
            t = self._steps * dt
            u = self.command(t)
            self._q_prev, self._q = self._q, self.axis.step(u)
            self._v += self._alpha * ((self._q - self._q_prev) / dt - self._v)
            self._steps += 1
            if self._steps % self._publish_every == 0:
                self._publisher.put(
                    JointState(
                        stamp=self._t0 + self._steps * dt,
                        q=(self._q,),
                        tau=(u,),
                        q_ref=(self.target,),
                    )
                )

    def finished(self) -> bool:
        return False

    def shutdown(self, now: float) -> bool:
        return True
