"""The XY plotter device, simulated: it runs its program (a line, an arc or a hand-pushed walk,
with the rotation stage turning) from the moment it starts, and publishes the palette's true
pose X_WP on its `palette` stream (simulation only: a real plotter knows its commands, not the
palette's pose — that is what the tracker is for).

With `plant = true` the palette is carried by servoed axes with friction
(`cellctl.dynamics.plotter`), so its true pose trails the program a little, the way a belt-driven
carrier does; otherwise it is the program itself.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from cellctl.bus.keys import key
from cellctl.bus.messages import PoseSample
from cellctl.bus.session import Bus, Publisher
from cellctl.devices.config import known_fields, refuse_unknown
from cellctl.devices.streams import PALETTE, pose_message
from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.planning.palette_motion import PaletteMotion

_MOTION_KEYS = {"kind", "speed", "extent", "heading_deg", "turn_rate", "turn_amplitude_deg", "seed"}


def motion_from_mapping(data: Mapping[str, Any], where: str) -> PaletteMotion:
    """A PaletteMotion from a file table (angles in degrees, speeds in m/s and rad/s)."""
    refuse_unknown(data, _MOTION_KEYS, where)
    args: dict[str, Any] = {
        k: data[k] for k in ("kind", "speed", "extent", "turn_rate", "seed") if k in data
    }
    if "heading_deg" in data:
        args["heading"] = math.radians(float(data["heading_deg"]))
    if "turn_amplitude_deg" in data:
        args["turn_amplitude"] = math.radians(float(data["turn_amplitude_deg"]))
    for name in ("speed", "extent", "turn_rate"):
        if name in args and (not isinstance(args[name], int | float) or args[name] < 0):
            raise ConfigError(f"{where}.{name}: {args[name]!r} is not a number ≥ 0")
    try:
        return PaletteMotion(**args)
    except ValueError as error:
        raise ConfigError(f"{where}: {error}") from None


@dataclass(frozen=True, kw_only=True)
class PlotterDeviceConfig:
    name: str = "plotter"
    rate_hz: float = 1000.0  # [Hz] axis servo / simulation rate
    publish_hz: float = 500.0  # [Hz] of the palette stream
    plant: bool = True  # servoed axes with friction carry the palette (False: ideal)
    motion: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> PlotterDeviceConfig:
        known_fields(cls, data, where)
        config = cls(**data)
        motion_from_mapping(config.motion, f"{where}.motion")  # validated here, once
        for name in ("rate_hz", "publish_hz"):
            if not getattr(config, name) > 0:
                raise ConfigError(f"{where}.{name}: must be positive")
        return config


class PlotterDevice:
    """Steps the palette carrier at `rate_hz` in pace with the wall clock."""

    def __init__(self, config: PlotterDeviceConfig) -> None:
        self.config = config
        self.name = config.name
        self.period = 1.0 / config.rate_hz
        self.motion = motion_from_mapping(config.motion, "plotter.motion")
        self._carrier: Any = None
        if config.plant:
            from cellctl.dynamics.plotter import PlotterConfig, PlotterPlant

            stage = self.motion.turn_rate > 0.0
            self._carrier = PlotterPlant(
                self.motion, PlotterConfig(dt=self.period, rotation_stage=stage)
            )
        self._publish_every = max(1, round(config.rate_hz / config.publish_hz))
        self._publisher: Publisher[PoseSample] | None = None
        self._t0 = 0.0
        self._steps = 0

    def attach(self, bus: Bus, cell: str, now: float) -> None:
        self._publisher = bus.publisher(key(cell, self.name, PALETTE), PoseSample)
        self._t0 = now

    def _step(self) -> Array:
        if self._carrier is not None:
            X_WP: Array = self._carrier.step().X_WP
            return X_WP
        return self.motion.X_WP(self._steps * self.period)

    def update(self, now: float) -> None:
        assert self._publisher is not None
        while self._t0 + (self._steps + 1) * self.period <= now:  # keep pace with the clock
            self._steps += 1
            X_WP = self._step()
            if self._steps % self._publish_every == 0:
                stamp = self._t0 + self._steps * self.period
                self._publisher.put(pose_message(stamp, X_WP, "W", "P"))

    def finished(self) -> bool:
        return False

    def shutdown(self, now: float) -> bool:
        return True
