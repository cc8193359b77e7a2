"""The XY plotter device, simulated: it runs its program (a line, an arc or a hand-pushed walk,
with the rotation stage turning) from the moment it starts, and publishes the palette's true
pose X_WP on its `palette` stream (simulation only: a real plotter knows its commands, not the
palette's pose — that is what the tracker is for).

With `plant = true` the palette is carried by servoed axes with friction
(`cellctl.dynamics.plotter`), so its true pose trails the program a little, the way a belt-driven
carrier does; otherwise it is the program itself.

With `driver = "roland_hpgl"` a real Roland-style plotter carries the palette: the program is
sent to it over its serial port (`port`) as absolute pen-up moves (`PA`) every 1/`command_hz`
seconds, W's origin at `origin_mm` on the plotter's bed. Nothing knows the palette's true pose
then but the tracker, so the `palette` stream is not published. A plain plotter has no rotation
stage: a program that turns is refused. On shutdown the driver stops the plotter (ESC.K, pen up).
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from cellctl.bus import clock
from cellctl.bus.keys import key
from cellctl.bus.messages import MotionChoice, Notice, PoseSample
from cellctl.bus.session import Bus, Publisher
from cellctl.devices.config import known_fields, refuse_unknown
from cellctl.devices.drivers import load_driver
from cellctl.devices.streams import MOTION_LOAD, NOTICE, PALETTE, pose_message
from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.planning.motion_switch import PoseProgram, SwitchedMotion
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
    driver: str = ""  # "" simulated; "roland_hpgl": a real plotter on `port`
    port: str = ""  # the driver's serial port
    origin_mm: tuple[float, float] = (140.0, 100.0)  # [mm] W's origin on the plotter's bed
    command_hz: float = 20.0  # [Hz] moves sent to a real plotter

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> PlotterDeviceConfig:
        known_fields(cls, data, where)
        values = dict(data)
        if "origin_mm" in values:
            values["origin_mm"] = tuple(float(c) for c in values["origin_mm"])
        config = cls(**values)
        motion = motion_from_mapping(config.motion, f"{where}.motion")  # validated here, once
        if config.driver not in ("", "roland_hpgl"):
            raise ConfigError(f"{where}.driver: {config.driver!r}; known: roland_hpgl")
        if config.driver and not config.port:
            raise ConfigError(f"{where}.port: the {config.driver} driver needs a serial port")
        if config.driver and motion.turn_rate > 0.0:
            raise ConfigError(f"{where}.motion.turn_rate: a plain plotter has no rotation stage")
        for name in ("rate_hz", "publish_hz", "command_hz"):
            if not getattr(config, name) > 0:
                raise ConfigError(f"{where}.{name}: must be positive")
        return config


class PlotterDevice:
    """Steps the palette carrier at `rate_hz` in pace with the wall clock."""

    def __init__(self, config: PlotterDeviceConfig) -> None:
        self.config = config
        self.name = config.name
        self.period = 1.0 / config.rate_hz
        motion = motion_from_mapping(config.motion, "plotter.motion")
        self.program: PoseProgram = motion  # the cell's motion, or a switch to another since
        self._stage = motion.turn_rate > 0.0  # a rotation stage: fitted for a turning motion
        self._new_motions: deque[tuple[str, PaletteMotion]] = deque()  # from the bus thread
        self._notices: Publisher[Notice] | None = None
        self._carrier: Any = None
        self._plotter: Any = None  # the real plotter's driver
        if config.driver:
            self._plotter = load_driver(config.driver).HpglPlotter(config.port)
            self._plotter.initialize()
        elif config.plant:
            from cellctl.dynamics.plotter import PlotterConfig, PlotterPlant

            self._carrier = PlotterPlant(
                motion, PlotterConfig(dt=self.period, rotation_stage=self._stage)
            )
        self._publish_every = max(1, round(config.rate_hz / config.publish_hz))
        self._publisher: Publisher[PoseSample] | None = None
        self._t0 = 0.0
        self._steps = 0  # plant steps taken (simulated)
        self._commanded = 0  # moves sent (a real plotter)

    def attach(self, bus: Bus, cell: str, now: float) -> None:
        self._publisher = bus.publisher(key(cell, self.name, PALETTE), PoseSample)
        self._notices = bus.publisher(key(cell, self.name, NOTICE), Notice)
        bus.subscribe(key(cell, "daemon", MOTION_LOAD), MotionChoice, self._on_motion)
        self._t0 = now

    def _on_motion(self, message: MotionChoice) -> None:
        """A program the daemon checked; refused here only if this plotter cannot run it."""
        try:
            motion = motion_from_mapping(json.loads(message.motion), f"motion {message.name!r}")
            if motion.turn_rate > 0.0 and not self._stage:
                raise ConfigError(f"motion {message.name!r} turns; this plotter has no stage")
        except ConfigError as error:
            self._notice(f"refused: {error}", refused=True)
            return
        self._new_motions.append((message.name, motion))

    def _notice(self, text: str, *, refused: bool = False) -> None:
        if self._notices is not None:
            self._notices.put(Notice(stamp=clock.now(), text=text, refused=refused))

    def _switch(self) -> None:
        """Blend from the running program into the next one, from the plotter's time now."""
        while self._new_motions:
            name, motion = self._new_motions.popleft()
            self.program = SwitchedMotion(self.program, motion, at=self._steps * self.period)
            if self._carrier is not None:
                self._carrier.set_program(self.program)
            self._notice(f"palette motion {name!r} from now (blended in over 2 s)")

    def _step(self) -> Array:
        if self._carrier is not None:
            X_WP: Array = self._carrier.step().X_WP
            return X_WP
        return self.program.X_WP(self._steps * self.period)

    def update(self, now: float) -> None:
        self._switch()
        if self._plotter is not None:
            self._command(now)
            return
        assert self._publisher is not None
        while self._t0 + (self._steps + 1) * self.period <= now:  # keep pace with the clock
            self._steps += 1
            X_WP = self._step()
            if self._steps % self._publish_every == 0:
                stamp = self._t0 + self._steps * self.period
                self._publisher.put(pose_message(stamp, X_WP, "W", "P"))

    def finished(self) -> bool:
        return False

    def _command(self, now: float) -> None:
        """Send the program's next point to the real plotter, when its period has come."""
        step = self.config.rate_hz / self.config.command_hz
        k = int((now - self._t0) / self.period / step)
        if k <= self._commanded:
            return
        self._commanded = k
        p = self.program.X_WP(k * step * self.period)[:3, 3]
        x0, y0 = self.config.origin_mm
        self._plotter.move_to(1e-3 * x0 + float(p[0]), 1e-3 * y0 + float(p[1]))

    def shutdown(self, now: float) -> bool:
        if self._plotter is not None:
            try:
                self._plotter.stop()  # ESC.K, pen up, at rest
            finally:
                self._plotter.close()
                self._plotter = None
        return True
