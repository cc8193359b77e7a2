"""The tracker device: the receiver R rides on the palette; each sample is published on `pose`
as X_SR, stamped when it was sampled.

With `sensor = "fastrak"` the samples come from a real Polhemus Fastrak through its serial driver
(`drivers/fastrak`; `spec = { port = "/dev/ttyUSB0", units = "cm", baud = 115200 }`), and are
published as they are read. The simulated sensors publish exactly the same messages:

In simulation the tracker needs the palette's true pose: it listens to the plotter's `palette`
stream (X_WP, simulation only) and carries it into the source frame through the cell's true
geometry, X_SR = X_BS⁻¹ · X_BW · X_WP · X_RP⁻¹. A sample taken at stamp t waits until the truth
at t is known (the plotter publishes every 2 ms), is measured by the sensor model (a Fastrak-like
`SimulatedTracker` or an `SimulatedLPS`), and is published at t + latency, stamped t. When the
plotter stops, the truth stops and so do the samples: the robot's watchdog sees a stale stream.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from cellctl.bus.keys import key
from cellctl.bus.messages import PoseSample
from cellctl.bus.session import Bus, Publisher
from cellctl.devices.config import frame_from_mapping, known_fields
from cellctl.devices.drivers import load_driver
from cellctl.devices.streams import PALETTE, POSE, pose_matrix, pose_message
from cellctl.errors import ConfigError
from cellctl.geometry import Array, interpolate_pose, inverse
from cellctl.sensors.tracker import SimulatedTracker, TrackerSample, TrackerSpec

if TYPE_CHECKING:  # imported where used: the LPS model only for an LPS cell
    from cellctl.sensors.lps import LpsSpec

logger = logging.getLogger("cellctl.devices.tracker")

SENSORS = ("fastrak-sim", "lps-sim", "fastrak")  # "fastrak": the real device, on a serial port
DRIVER_KEYS = {"port", "units", "baud"}
TRUTH_KEPT = 200  # plotter truth samples kept for interpolation (0.4 s at 500 Hz)


class SensorModel(Protocol):
    period: float

    def measure(self, stamp: float, X_SR_true: Array) -> TrackerSample | None: ...


@dataclass(frozen=True, kw_only=True)
class TrackerDeviceConfig:
    name: str = "tracker"
    sensor: str = "fastrak-sim"
    plotter: str = "plotter"  # whose `palette` stream is the truth
    spec: Mapping[str, Any] = field(default_factory=dict)  # TrackerSpec (or LPS spec) fields
    X_BS: Array = field(default_factory=lambda: np.eye(4))  # [m] true source pose in B
    X_BW: Array = field(default_factory=lambda: np.eye(4))  # [m] true plotter frame in B
    X_RP: Array = field(default_factory=lambda: np.eye(4))  # [m] palette in the receiver frame

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> TrackerDeviceConfig:
        known_fields(cls, data, where)
        frames = {
            name: frame_from_mapping(data[name], f"{where}.{name}")
            for name in ("X_BS", "X_BW", "X_RP")
            if name in data
        }
        config = cls(**{**data, **frames})
        if config.sensor not in SENSORS:
            raise ConfigError(f"{where}.sensor: {config.sensor!r}; known: {', '.join(SENSORS)}")
        if config.sensor == "fastrak-sim":  # the spec built here, before any process starts
            tracker_spec(config, where)
        elif config.sensor == "lps-sim":
            lps_spec(config, where)
        return config


def tracker_spec(config: TrackerDeviceConfig, where: str = "tracker") -> TrackerSpec:
    """The simulated Fastrak's spec from the config's `spec` table: its keys and their types
    checked, then its values (TrackerSpec's own checks)."""
    known_fields(TrackerSpec, config.spec, f"{where}.spec")
    spec = dict(config.spec)
    for name in ("volume_center_S", "volume_half_size"):
        if name in spec:
            spec[name] = tuple(spec[name])
    try:
        return TrackerSpec(**spec)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{where}.spec: {error}") from None


def sensor_model(config: TrackerDeviceConfig, where: str = "tracker") -> SensorModel:
    """The sensor model the config names, its spec validated."""
    if config.sensor == "lps-sim":
        from cellctl.sensors.lps import SimulatedLps

        return SimulatedLps(lps_spec(config, where))
    return SimulatedTracker(tracker_spec(config, where))


def lps_spec(config: TrackerDeviceConfig, where: str = "tracker") -> LpsSpec:
    """The simulated LPS's spec from the config's `spec` table, checked as `tracker_spec`."""
    from cellctl.sensors.lps import LpsSpec

    known_fields(LpsSpec, config.spec, f"{where}.spec")
    try:
        return LpsSpec(**dict(config.spec))
    except TypeError as error:
        raise ConfigError(f"{where}.spec: {error}") from None


class FastrakSource:
    """The real device through its driver: configured, streaming, read without blocking."""

    def __init__(self, spec: Mapping[str, Any], where: str) -> None:
        unknown = sorted(set(spec) - DRIVER_KEYS)
        if unknown or "port" not in spec:
            raise ConfigError(
                f"{where}.spec: the fastrak sensor takes {', '.join(sorted(DRIVER_KEYS))} "
                f"(port required); got {', '.join(sorted(spec)) or 'nothing'}"
            )
        fastrak = load_driver("fastrak")
        options = {k: spec[k] for k in ("units", "baud") if k in spec}
        self.driver = fastrak.FastrakDriver(str(spec["port"]), **options)
        self.driver.open()
        self.driver.start()

    def drain(self) -> list[tuple[float, Array]]:
        out = []
        while (record := self.driver.read(timeout=0.0)) is not None:
            out.append((record.stamp, record.X_SR()))
        return out

    def close(self) -> None:
        self.driver.close()


class TrackerDevice:
    """A tracker on the bus: simulated from the plotter's truth, or the real device."""

    def __init__(self, config: TrackerDeviceConfig) -> None:
        self.config = config
        self.name = config.name
        self._source = FastrakSource(config.spec, "tracker") if config.sensor == "fastrak" else None
        self.sensor = sensor_model(config) if self._source is None else None
        self.period = 0.001  # [s] checked every 1 ms; samples go out at the sensor's own rate
        self._X_SW = inverse(config.X_BS) @ config.X_BW
        self._X_PR = inverse(config.X_RP)
        self._truth: deque[tuple[float, Array]] = deque(maxlen=TRUTH_KEPT)
        self._next_stamp: float | None = None
        self._pending: deque[TrackerSample] = deque()
        self._publisher: Publisher[PoseSample] | None = None

    def attach(self, bus: Bus, cell: str, now: float) -> None:
        self._publisher = bus.publisher(key(cell, self.name, POSE), PoseSample)
        if self._source is not None:
            return  # the real device needs no truth
        bus.subscribe(key(cell, self.config.plotter, PALETTE), PoseSample, self._on_truth)

    def _on_truth(self, message: PoseSample) -> None:
        self._truth.append((message.stamp, pose_matrix(message)))

    def _truth_at(self, t: float) -> Array | None:
        """X_WP at t, if the truth brackets t (None: not known yet, or too old to keep)."""
        truth = list(self._truth)  # a snapshot: the subscriber thread appends meanwhile
        if len(truth) < 2 or truth[-1][0] < t or truth[0][0] > t:
            return None
        for (t0, X0), (t1, X1) in zip(truth[-2::-1], truth[:0:-1], strict=True):
            if t0 <= t:
                return interpolate_pose(t, t0, X0, t1, X1)
        return None

    def update(self, now: float) -> None:
        assert self._publisher is not None
        if self._source is not None:
            for stamp, X_SR in self._source.drain():
                self._publisher.put(pose_message(stamp, X_SR, "S", "R"))
            return
        assert self.sensor is not None
        if self._next_stamp is None:
            if not self._truth:
                return
            self._next_stamp = self._truth[-1][0]  # start sampling where the truth starts
        while self._next_stamp <= now:
            X_WP = self._truth_at(self._next_stamp)
            if X_WP is None:
                if self._truth and self._truth[-1][0] >= self._next_stamp:
                    self._next_stamp += self.sensor.period  # a hole in the truth: skip it
                    continue
                break  # the truth is not there yet: wait for it
            sample = self.sensor.measure(self._next_stamp, self._X_SW @ X_WP @ self._X_PR)
            if sample is not None:  # an LPS can lose its line of sight
                self._pending.append(sample)
            self._next_stamp += self.sensor.period
        while self._pending and self._pending[0].available <= now:
            sample = self._pending.popleft()
            self._publisher.put(pose_message(sample.stamp, sample.X_SR, "S", "R"))

    def finished(self) -> bool:
        return False

    def shutdown(self, now: float) -> bool:
        if self._source is not None:
            self._source.close()  # continuous mode off, port closed
        return True
