"""The robot device's settings, as a cell file's [robot] table gives them.

Apart from the device (`cellctl.devices.robot`) so that reading a cell file does not import
the robot's servo, plant and pinocchio (≈ 0.15 s): `cellctl run --view` reads the cell while
the browser loads its page, on the same two cores.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cellctl.devices.config import frame_from_mapping, known_fields
from cellctl.errors import ConfigError
from cellctl.geometry import Array


@dataclass(frozen=True, kw_only=True)
class RobotDeviceConfig:
    name: str = "robot"
    robot: str = "crs-a255"  # robot file in robots/
    task: str = ""  # task file (TOML); required
    rate_hz: float = 1000.0  # [Hz] servo rate
    setpoint_rate_hz: float = 1000.0  # [Hz] estimator, IK and ruckig rate (divides rate_hz)
    publish_hz: float = 250.0  # [Hz] of the joints and task streams
    bandwidth_hz: float = 15.0  # [Hz] PD placement per joint
    tracker: str = "tracker"  # device whose `pose` stream is X_SR
    tracker_rate_hz: float = 120.0  # [Hz] expected sample rate (for the watchdog)
    tracker_latency_s: float = 0.008  # [s] budget: sensor latency plus the bus
    stale_periods: float = 3.0  # tracker periods without a sample before a stop
    depends_on: tuple[str, ...] = ("tracker", "plotter")  # a device going down stops the robot
    X_BS: Array = field(default_factory=lambda: np.eye(4))  # [m] the source in B, as calibrated
    X_RP: Array = field(default_factory=lambda: np.eye(4))  # [m] the palette in R
    calibration: str = ""  # calibration file: X_BS and the field correction ("" none)
    use_correction: bool = True  # apply the calibration's field correction
    autostart: bool = True  # start the task as soon as the tracker has warmed up

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> RobotDeviceConfig:
        known_fields(cls, data, where)
        values = dict(data)
        for name in ("X_BS", "X_RP"):
            if name in values:
                values[name] = frame_from_mapping(values[name], f"{where}.{name}")
        if "depends_on" in values:
            values["depends_on"] = tuple(values["depends_on"])
        config = cls(**values)
        if not config.task:
            raise ConfigError(f"{where}.task: a robot needs a task file")
        for name in (
            "rate_hz",
            "setpoint_rate_hz",
            "publish_hz",
            "tracker_rate_hz",
            "stale_periods",
        ):
            if not getattr(config, name) > 0:
                raise ConfigError(f"{where}.{name}: must be positive")
        return config
