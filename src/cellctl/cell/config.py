"""Cell files: which devices a cell holds, how they are set, and how the processes meet.

    [cell]      name, task (file, relative to the cell file), calibration (file), duration [s],
                compare_uncorrected (also run without the field correction, for the report)
    [bus]       mode = "peer" (default: a mesh on loopback, the daemon listening on `port` and
                device i on port + i, each connecting to those started before it) or
                "client" (every process a client of the router at `connect`)
    [world]     the simulated cell's true geometry: X_BW (plotter frame in the robot base),
                X_BS (tracker source), X_RP (palette in the receiver frame); frames as
                { xyz_mm = [...], rpy_deg = [...] }
    [robot]     `cellctl.devices.robot.RobotDeviceConfig` fields
    [plotter]   `cellctl.devices.plotter.PlotterDeviceConfig` fields, `motion` a table
    [tracker]   `cellctl.devices.tracker.TrackerDeviceConfig` fields, `spec` a table

Every device gets its own table plus what the world gives it: the tracker the true geometry
(simulation), the robot only X_RP (the receiver's mounting, known by construction) — its X_BS
comes from the calibration file.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cellctl.bus.config import LOOPBACK, BusConfig
from cellctl.bus.keys import check_part
from cellctl.devices.config import frame_from_mapping, frame_to_list, refuse_unknown
from cellctl.devices.plotter import PlotterDeviceConfig, motion_from_mapping
from cellctl.devices.robot import RobotDeviceConfig
from cellctl.devices.tracker import TrackerDeviceConfig
from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.planning.palette_motion import PaletteMotion

TABLES = ("cell", "bus", "world", "robot", "plotter", "tracker")
DEVICE_ORDER = ("plotter", "tracker", "robot")  # started in this order: truth, sensor, arm
DEFAULT_PORT = 7447


@dataclass(frozen=True)
class MeshPlan:
    """Who listens where and connects to whom."""

    mode: str
    host: str
    port: int
    connect: tuple[str, ...]  # client mode: the router

    def daemon(self) -> BusConfig:
        if self.mode == "client":
            return BusConfig(mode="client", connect=self.connect)
        return BusConfig(listen=(self._endpoint(0),))

    def device_args(self, index: int) -> list[str]:
        """Command-line bus arguments of the index-th device (1-based)."""
        if self.mode == "client":
            return ["--mode", "client", *(a for c in self.connect for a in ("--connect", c))]
        args = ["--listen", self._endpoint(index)]
        for earlier in range(index):
            args += ["--connect", self._endpoint(earlier)]
        return args

    def _endpoint(self, index: int) -> str:
        return f"tcp/{self.host}:{self.port + index}"


@dataclass(frozen=True)
class CellFile:
    path: Path
    name: str
    task: Path
    calibration: Path | None
    duration: float | None
    compare_uncorrected: bool
    bus: MeshPlan
    X_BW: Array
    X_BS: Array
    X_RP: Array
    tables: Mapping[str, Mapping[str, Any]] = field(repr=False)

    @property
    def motion(self) -> PaletteMotion:
        return motion_from_mapping(self.tables["plotter"].get("motion", {}), "plotter.motion")

    def with_port(self, port: int) -> CellFile:
        plan = MeshPlan(self.bus.mode, self.bus.host, port, self.bus.connect)
        return _replace(self, bus=plan)

    def with_task(self, task: Path) -> CellFile:
        return _replace(self, task=task)

    def with_calibration(self, calibration: Path | None) -> CellFile:
        return _replace(self, calibration=calibration)

    def device_config(self, kind: str, *, use_correction: bool = True) -> dict[str, Any]:
        """The JSON-able table a device process is started with."""
        table = dict(self.tables.get(kind, {}))
        if kind == "robot":
            table.update(task=str(self.task), X_RP=frame_to_list(self.X_RP))
            table["use_correction"] = use_correction and table.get("use_correction", True)
            if self.calibration is not None:
                table["calibration"] = str(self.calibration)
            elif "X_BS" not in table:
                # No calibration named: the source pose is taken as known exactly (the report
                # says so); a real cell names a calibration file.
                table["X_BS"] = frame_to_list(self.X_BS)
        elif kind == "tracker":
            table.update(
                X_BS=frame_to_list(self.X_BS),
                X_BW=frame_to_list(self.X_BW),
                X_RP=frame_to_list(self.X_RP),
            )
        return table


def _replace(cell: CellFile, **changes: Any) -> CellFile:
    from dataclasses import replace

    return replace(cell, **changes)


def _table(data: Mapping[str, Any], name: str, where: str) -> dict[str, Any]:
    value = data.get(name, {})
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: [{name}] is not a table")
    return dict(value)


def _mesh(bus: Mapping[str, Any], where: str) -> MeshPlan:
    refuse_unknown(bus, {"mode", "host", "port", "connect"}, where)
    mode = bus.get("mode", "peer")
    port = bus.get("port", DEFAULT_PORT)
    if mode not in ("peer", "client"):
        raise ConfigError(f"{where}.mode: {mode!r} is not 'peer' or 'client'")
    if not isinstance(port, int) or not 1 <= port <= 65000:
        raise ConfigError(f"{where}.port: {port!r} is not a port number")
    connect = tuple(bus.get("connect", ()))
    if mode == "client" and not connect:
        raise ConfigError(f"{where}.connect: client mode needs the router's endpoint")
    if connect:
        BusConfig(mode=mode, connect=connect)  # validates the endpoints
    return MeshPlan(mode, str(bus.get("host", LOOPBACK)), port, connect)


def load_cell(path: str | Path) -> CellFile:
    """Parse and check a cell file; every device table is validated here, before any process
    starts, so a mistake is reported with the file and the key."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the cell file: {error.strerror}") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML: {error}") from None
    refuse_unknown(data, set(TABLES), f"{path}: tables")
    where = str(path)
    cell = _table(data, "cell", where)
    refuse_unknown(
        cell, {"name", "task", "calibration", "duration", "compare_uncorrected"}, f"{where} [cell]"
    )
    name = check_part(f"{where} [cell].name", cell.get("name", path.stem))
    if "task" not in cell:
        raise ConfigError(f"{where} [cell].task: a cell needs a task file")
    task = (path.parent / str(cell["task"])).resolve()
    calibration = (
        (path.parent / str(cell["calibration"])).resolve() if "calibration" in cell else None
    )
    duration = cell.get("duration")
    if duration is not None and not (isinstance(duration, int | float) and duration > 0):
        raise ConfigError(f"{where} [cell].duration: {duration!r} is not a positive time [s]")
    world = _table(data, "world", where)
    frames = {
        n: frame_from_mapping(world[n], f"{where} [world].{n}") if n in world else None
        for n in ("X_BW", "X_BS", "X_RP")
    }
    for n, X in frames.items():
        if X is None:
            raise ConfigError(f"{where} [world].{n}: missing (the simulated cell's true geometry)")
    tables = {kind: _table(data, kind, where) for kind in DEVICE_ORDER}
    cell_file = CellFile(
        path=path,
        name=name,
        task=task,
        calibration=calibration,
        duration=float(duration) if duration is not None else None,
        compare_uncorrected=bool(cell.get("compare_uncorrected", False)),
        bus=_mesh(_table(data, "bus", where), f"{where} [bus]"),
        X_BW=frames["X_BW"],  # type: ignore[arg-type]
        X_BS=frames["X_BS"],  # type: ignore[arg-type]
        X_RP=frames["X_RP"],  # type: ignore[arg-type]
        tables=tables,
    )
    robot = dict(cell_file.device_config("robot"))
    robot.pop("calibration", None)  # may not exist yet: `cellctl run` makes it
    RobotDeviceConfig.from_mapping(robot, f"{where} [robot]")
    PlotterDeviceConfig.from_mapping(cell_file.device_config("plotter"), f"{where} [plotter]")
    TrackerDeviceConfig.from_mapping(cell_file.device_config("tracker"), f"{where} [tracker]")
    return cell_file
