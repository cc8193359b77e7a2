"""Cell files: which devices a cell holds, how they are set, and how the processes meet.

    [cell]      name, task (file, relative to the cell file), calibration (file), duration [s],
                compare_uncorrected (also run without the field correction, for the report)
    [bus]       mode = "peer" (default: a mesh on loopback, the daemon listening on `port` and
                device i on port + i, each connecting to those started before it) or
                "client" (every process a client of the router at `connect`)
    [world]     the simulated cell's true geometry: X_BW (plotter frame in the robot base),
                X_BS (tracker source), X_RP (palette in the receiver frame); frames as
                { xyz_mm = [...], rpy_deg = [...] }
    [robot]     `cellctl.devices.robot_config.RobotDeviceConfig` fields; `robot` a name under
                robots/ or a robot file (relative to the cell file), read with the cell
    [plotter]   `cellctl.devices.plotter.PlotterDeviceConfig` fields, `motion` a table
    [tracker]   `cellctl.devices.tracker.TrackerDeviceConfig` fields, `spec` a table
    [juggler]   a rig beside the robot (or alone): `cellctl.devices.juggler.JugglerDeviceConfig`
    [pendulum]  another rig: `cellctl.devices.pendulum.PendulumDeviceConfig`

A cell holds the fixtureless robot cell when it has a [robot] table (then [world] and the task are
required), any of the rigs, or both: `cells/lab.toml` holds every rig on one bus.

Every device gets its own table plus what the world gives it: the tracker the true geometry
(simulation), the robot only X_RP (the receiver's mounting, known by construction) — its X_BS
comes from the calibration file.
"""

from __future__ import annotations

import importlib
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from cellctl.bus.config import LOOPBACK, BusConfig
from cellctl.bus.keys import check_part
from cellctl.devices.config import frame_from_mapping, frame_to_list, refuse_unknown
from cellctl.devices.plotter import PlotterDeviceConfig, motion_from_mapping
from cellctl.devices.robot_config import RobotDeviceConfig
from cellctl.devices.tracker import TrackerDeviceConfig
from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.robots import load_arm
from cellctl.tomlfile import read_toml

ARM_DEVICES = ("plotter", "tracker", "robot")  # started in this order: truth, sensor, arm
RIG_CONFIGS = {  # rig kind: its device's config class (module, name), imported when checked
    "juggler": ("cellctl.devices.juggler", "JugglerDeviceConfig"),
    "pendulum": ("cellctl.devices.pendulum", "PendulumDeviceConfig"),
}
TABLES = ("cell", "bus", "world", *ARM_DEVICES, *RIG_CONFIGS)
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
class ArmCell:
    """The fixtureless robot cell inside a cell file: the robot, the plotter, the tracker, the
    task they run and the simulated world's true geometry."""

    task: Path
    calibration: Path | None
    compare_uncorrected: bool
    X_BW: Array
    X_BS: Array
    X_RP: Array
    tables: Mapping[str, Mapping[str, Any]] = field(repr=False)

    @property
    def robot(self) -> str:
        """The robot: a name under robots/, or a robot file's absolute path (`_robot_file`)."""
        return str(self.tables["robot"]["robot"])

    @property
    def motion(self) -> PaletteMotion:
        return motion_from_mapping(self.tables["plotter"].get("motion", {}), "plotter.motion")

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


@dataclass(frozen=True)
class CellFile:
    """A cell: the fixtureless robot cell (`arm`, when the file has a [robot] table), the rigs
    beside it (`rigs`: each rig device's table by kind), and how their processes meet."""

    path: Path
    name: str
    duration: float | None
    bus: MeshPlan
    arm: ArmCell | None
    rigs: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    @property
    def devices(self) -> tuple[str, ...]:
        """Every device kind of the cell, in start order (the mesh's index order): the rigs
        first, so their start-up is over before the robot cell's 1 kHz loops begin."""
        return tuple(self.rigs) + (ARM_DEVICES if self.arm is not None else ())

    def require_arm(self) -> ArmCell:
        if self.arm is None:
            raise ConfigError(f"{self.path}: the cell has no robot (no [robot] table)")
        return self.arm

    def check_plot(self, plot: Path | None) -> None:
        """A plot draws the robot's ink and tip error: refused for a cell with no robot before
        anything runs (it had been refused after the rigs' whole campaign)."""
        if plot is not None and self.arm is None:
            rigs = ", ".join(self.rigs) or "none"
            raise ConfigError(
                f"{self.path}: --plot draws the robot's ink and tip error, and the cell has "
                f"no robot (rigs: {rigs})"
            )

    # The arm's parts, for the many callers that only deal with the fixtureless cell.
    @property
    def task(self) -> Path:
        return self.require_arm().task

    @property
    def calibration(self) -> Path | None:
        return self.require_arm().calibration

    @property
    def compare_uncorrected(self) -> bool:
        return self.arm is not None and self.arm.compare_uncorrected

    @property
    def X_BW(self) -> Array:
        return self.require_arm().X_BW

    @property
    def X_BS(self) -> Array:
        return self.require_arm().X_BS

    @property
    def X_RP(self) -> Array:
        return self.require_arm().X_RP

    @property
    def tables(self) -> Mapping[str, Mapping[str, Any]]:
        return self.require_arm().tables

    @property
    def robot(self) -> str:
        return self.require_arm().robot

    @property
    def motion(self) -> PaletteMotion:
        return self.require_arm().motion

    def device_config(self, kind: str, *, use_correction: bool = True) -> dict[str, Any]:
        """The JSON-able table the `kind` device's process is started with."""
        if kind in self.rigs:
            return dict(self.rigs[kind])
        return self.require_arm().device_config(kind, use_correction=use_correction)

    def with_port(self, port: int) -> CellFile:
        return replace(self, bus=MeshPlan(self.bus.mode, self.bus.host, port, self.bus.connect))

    def with_task(self, task: Path) -> CellFile:
        return replace(self, arm=replace(self.require_arm(), task=task))

    def with_calibration(self, calibration: Path | None) -> CellFile:
        return replace(self, arm=replace(self.require_arm(), calibration=calibration))

    def with_rig_settings(self, kind: str, **settings: Any) -> CellFile:
        """The cell with `settings` overriding the `kind` rig's table (checked again)."""
        if kind not in self.rigs:
            held = ", ".join(self.rigs) or "none"
            raise ConfigError(f"{self.path}: the cell holds no {kind} rig (rigs: {held})")
        table = {**self.rigs[kind], **settings}
        check_rig(kind, table, f"{self.path} [{kind}]")
        return replace(self, rigs={**self.rigs, kind: table})


def check_rig(kind: str, table: Mapping[str, Any], where: str) -> None:
    """Validate a rig's table with its device's own config class, before any process starts."""
    module_name, class_name = RIG_CONFIGS[kind]
    config_class = getattr(importlib.import_module(module_name), class_name)
    config_class.from_mapping(table, where)


def _table(data: Mapping[str, Any], name: str, where: str) -> dict[str, Any]:
    value = data.get(name, {})
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: [{name}] is not a table")
    return dict(value)


def _robot_file(robot: dict[str, Any], path: Path) -> dict[str, Any]:
    """The [robot] table with its robot file settled: a name under robots/ as it is, a path
    (ending .toml) relative to the cell file, as task files are. The file is read now, so that
    a bad one is refused naming this field before any process starts, and every process gets
    the absolute path, whatever its working directory."""
    where = f"{path} [robot].robot"
    name = robot.get("robot", RobotDeviceConfig.robot)
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{where}: expected a robot name or a robot file, got {name!r}")
    if name.endswith(".toml"):
        name = str((path.parent / name).resolve())
    try:
        load_arm(name)
    except ConfigError as error:
        raise ConfigError(f"{where}: {error}") from None
    return {**robot, "robot": name}


_HOST = re.compile(r"[A-Za-z0-9]([A-Za-z0-9.-]{0,252})|\[?[0-9A-Fa-f:.]+\]?", re.ASCII)


def _mesh(bus: Mapping[str, Any], where: str) -> MeshPlan:
    refuse_unknown(bus, {"mode", "host", "port", "connect"}, where)
    mode = bus.get("mode", "peer")
    port = bus.get("port", DEFAULT_PORT)
    if mode not in ("peer", "client"):
        raise ConfigError(f"{where}.mode: {mode!r} is not 'peer' or 'client'")
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65000:
        raise ConfigError(f"{where}.port: {port!r} is not a port number")
    host, connect = bus.get("host", LOOPBACK), bus.get("connect", [])
    if not isinstance(host, str) or not _HOST.fullmatch(host):
        raise ConfigError(f"{where}.host: {host!r} is not an IP address or a host name")
    if not isinstance(connect, list) or not all(isinstance(e, str) for e in connect):
        raise ConfigError(f"{where}.connect: {connect!r} is not a list of endpoints")
    connect = tuple(connect)
    if mode == "client" and not connect:
        raise ConfigError(f"{where}.connect: client mode needs the router's endpoint")
    if connect:
        BusConfig(mode=mode, connect=connect)  # validates the endpoints
    return MeshPlan(mode, host, port, connect)


def load_cell(path: str | Path) -> CellFile:
    """Parse and check a cell file; every device table is validated here, before any process
    starts, so a mistake is reported with the file and the key."""
    path = Path(path)
    _, data = read_toml(path, "cell file")
    refuse_unknown(data, set(TABLES), f"{path}: tables")
    where = str(path)
    cell = _table(data, "cell", where)
    refuse_unknown(
        cell, {"name", "task", "calibration", "duration", "compare_uncorrected"}, f"{where} [cell]"
    )
    name = check_part(f"{where} [cell].name", cell.get("name", path.stem))
    duration = cell.get("duration")
    if duration is not None and (
        isinstance(duration, bool)
        or not (isinstance(duration, int | float) and 0 < duration < math.inf)
    ):
        raise ConfigError(f"{where} [cell].duration: {duration!r} is not a positive time [s]")
    rigs = {kind: _table(data, kind, where) for kind in RIG_CONFIGS if kind in data}
    for kind, table in rigs.items():
        check_rig(kind, table, f"{where} [{kind}]")
    arm = _arm(data, cell, path) if "robot" in data else None
    if arm is None:
        stray = sorted(set(data) & {"world", "plotter", "tracker"}) + sorted(
            set(cell) & {"task", "calibration", "compare_uncorrected"}
        )
        if stray:
            raise ConfigError(f"{where}: {', '.join(stray)} belong to a robot; the cell has none")
        if not rigs:
            raise ConfigError(f"{where}: the cell holds no device ([robot] or a rig table)")
    _check_device_names(arm.tables if arm is not None else {}, rigs, where)
    return CellFile(
        path=path,
        name=name,
        duration=float(duration) if duration is not None else None,
        bus=_mesh(_table(data, "bus", where), f"{where} [bus]"),
        arm=arm,
        rigs=rigs,
    )


def _check_device_names(
    arm_tables: Mapping[str, Mapping[str, Any]], rigs: Mapping[str, Mapping[str, Any]], where: str
) -> None:
    """Each device's name is a valid key part, no two alike (two processes on one key would
    wait for each other's liveliness in vain), and the devices the robot and the tracker name
    are in the cell (a typo would leave the robot waiting for a tracker that never comes)."""
    names: dict[str, str] = {}  # name: the table that gives it
    for kind, table in {**arm_tables, **rigs}.items():
        name = check_part(f"{where} [{kind}].name", table.get("name", kind))
        if name in names:
            raise ConfigError(f"{where} [{kind}].name: {name!r} is [{names[name]}]'s name too")
        names[name] = kind
    if not arm_tables:
        return
    robot, tracker = arm_tables["robot"], arm_tables["tracker"]
    named = [("robot", "tracker", robot.get("tracker", "tracker"))]
    named += [("robot", "depends_on", d) for d in robot.get("depends_on", ("tracker", "plotter"))]
    named += [("tracker", "plotter", tracker.get("plotter", "plotter"))]
    for kind, key, device in named:
        if device not in names:
            raise ConfigError(
                f"{where} [{kind}].{key}: no device {device!r} in the cell; it has "
                f"{', '.join(sorted(names))}"
            )


def _flag(table: Mapping[str, Any], key: str, where: str) -> bool:
    value = table.get(key, False)
    if not isinstance(value, bool):
        raise ConfigError(f"{where}.{key}: {value!r} is not true or false")
    return value


def _arm(data: Mapping[str, Any], cell: Mapping[str, Any], path: Path) -> ArmCell:
    where = str(path)
    if "task" not in cell:
        raise ConfigError(f"{where} [cell].task: a cell with a robot needs a task file")
    for key in ("task", "calibration"):
        if key in cell and not (isinstance(cell[key], str) and cell[key]):
            raise ConfigError(f"{where} [cell].{key}: {cell[key]!r} is not a file name")
    task = (path.parent / cell["task"]).resolve()
    calibration = (path.parent / cell["calibration"]).resolve() if "calibration" in cell else None
    world = _table(data, "world", where)
    frames = {
        n: frame_from_mapping(world[n], f"{where} [world].{n}") if n in world else None
        for n in ("X_BW", "X_BS", "X_RP")
    }
    for n, X in frames.items():
        if X is None:
            raise ConfigError(f"{where} [world].{n}: missing (the simulated cell's true geometry)")
    tables = {kind: _table(data, kind, where) for kind in ARM_DEVICES}
    tables["robot"] = _robot_file(tables["robot"], path)
    arm = ArmCell(
        task=task,
        calibration=calibration,
        compare_uncorrected=_flag(cell, "compare_uncorrected", f"{where} [cell]"),
        X_BW=frames["X_BW"],  # type: ignore[arg-type]
        X_BS=frames["X_BS"],  # type: ignore[arg-type]
        X_RP=frames["X_RP"],  # type: ignore[arg-type]
        tables=tables,
    )
    robot = dict(arm.device_config("robot"))
    robot.pop("calibration", None)  # may not exist yet: `cellctl run` makes it
    RobotDeviceConfig.from_mapping(robot, f"{where} [robot]")
    PlotterDeviceConfig.from_mapping(arm.device_config("plotter"), f"{where} [plotter]")
    TrackerDeviceConfig.from_mapping(arm.device_config("tracker"), f"{where} [tracker]")
    return arm
