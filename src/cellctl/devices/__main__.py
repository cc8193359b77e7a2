"""Run one device as its own process:

    python -m cellctl.devices KIND --cell NAME --config JSON [--listen EP]... [--connect EP]... \
        [--mode peer|client] [--duration S] [--nice N] [--supervisor PID]

KIND: robot, plotter, tracker, dc-motor, juggler or pendulum.

The cell daemon starts each device this way; the JSON is the device's table of the cell file.
The device stops by itself, as on SIGINT, once its supervisor is gone: the process PID (by
default the one that started it), seen as its parent process no longer being that one.
Exit codes: 0 left in a safe state, 1 could not reach one, 2 bad configuration.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from cellctl.bus.config import BusConfig
from cellctl.devices.runner import PRIORITY, Device, run_device, setup_priority
from cellctl.errors import CellctlError, ConfigError


def _robot(data: Mapping[str, Any]) -> Device:
    from cellctl.devices.robot import RobotDevice
    from cellctl.devices.robot_config import RobotDeviceConfig

    return RobotDevice(RobotDeviceConfig.from_mapping(data, "robot"))


def _plotter(data: Mapping[str, Any]) -> Device:
    from cellctl.devices.plotter import PlotterDevice, PlotterDeviceConfig

    return PlotterDevice(PlotterDeviceConfig.from_mapping(data, "plotter"))


def _tracker(data: Mapping[str, Any]) -> Device:
    from cellctl.devices.tracker import TrackerDevice, TrackerDeviceConfig

    return TrackerDevice(TrackerDeviceConfig.from_mapping(data, "tracker"))


def _dc_motor(data: Mapping[str, Any]) -> Device:
    from cellctl.devices.dc_motor import DcMotorDevice, DcMotorDeviceConfig

    return DcMotorDevice(DcMotorDeviceConfig.from_mapping(data, "dc-motor"))


def _juggler(data: Mapping[str, Any]) -> Device:
    from cellctl.devices.juggler import JugglerDevice, JugglerDeviceConfig

    return JugglerDevice(JugglerDeviceConfig.from_mapping(data, "juggler"))


def _pendulum(data: Mapping[str, Any]) -> Device:
    from cellctl.devices.pendulum import PendulumDevice, PendulumDeviceConfig

    return PendulumDevice(PendulumDeviceConfig.from_mapping(data, "pendulum"))


KINDS: dict[str, Callable[[Mapping[str, Any]], Device]] = {
    "dc-motor": _dc_motor,
    "juggler": _juggler,
    "pendulum": _pendulum,
    "robot": _robot,
    "plotter": _plotter,
    "tracker": _tracker,
}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cellctl.devices", description=__doc__)
    parser.add_argument("kind", choices=sorted(KINDS))
    parser.add_argument("--cell", required=True)
    parser.add_argument("--config", default="{}", help="the device's settings as JSON")
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--connect", action="append", default=[])
    parser.add_argument("--mode", default="peer", choices=("peer", "client"))
    parser.add_argument("--duration", type=float, default=None, help="[s] then stop")
    parser.add_argument(
        "--nice", type=int, default=PRIORITY, help=f"the process's nice value ({PRIORITY})"
    )
    parser.add_argument(
        "--supervisor",
        type=int,
        default=os.getppid(),
        metavar="PID",
        help="the pid of this process's parent, its supervisor: once the parent is another "
        "process (the supervisor died), the device stops (default: the parent at start)",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO, format=f"%(asctime)s {args.kind}: %(levelname)s %(message)s"
    )
    setup_priority(args.nice)  # run_device sets args.nice once the device is built
    try:
        data = json.loads(args.config)
        if not isinstance(data, dict):
            raise ConfigError("--config: not a JSON object")
        device = KINDS[args.kind](data)
        bus = BusConfig(mode=args.mode, listen=tuple(args.listen), connect=tuple(args.connect))
    except json.JSONDecodeError as error:
        logging.error("--config is not JSON: %s", error)
        return 2
    except CellctlError as error:
        logging.error("%s", error)
        return 2
    return run_device(
        device, bus, args.cell, duration=args.duration, nice=args.nice, supervisor=args.supervisor
    )


if __name__ == "__main__":
    sys.exit(main())
