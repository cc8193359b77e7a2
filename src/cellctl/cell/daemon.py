"""`cellctl run`: start a cell's devices as processes on Zenoh, supervise them, record every
stream, and end the run with the robot and the rigs at rest.

One run is one *phase* per configuration: the cell as calibrated, and — when the cell asks for
`compare_uncorrected` — the same cell again without the field correction, so the report shows
what the calibration is worth. Each phase:

1. the daemon opens the bus (listening first) and the recorder subscribes to every stream;
2. it starts the cell's rigs (if any), then the plotter, the tracker and the robot, each its
   own process, and waits for their liveliness tokens;
3. the robot starts by itself once the tracker has warmed up, approaches the task's start and
   draws; the daemon shows progress from the robot's `task` stream (a cell of rigs only: from
   their `outcome` streams); an operator's task or palette-motion choice is checked and handed
   on meanwhile (`cell.choices`);
4. the phase ends when the robot is done (at rest at the end of the task) and every rig has
   finished its trials ("task done"; a rig whose summary says it was `stopped` early, by an
   e-stop or someone's stop command, ends it "<rig> stopped: <why>" instead), stopped and
   holding (a safety stop: stale tracker, device down, e-stop), out of time (`--duration`), or
   on Ctrl-C; in the last two the daemon asks the robot and the rigs to stop and waits until
   they are at rest;
5. the devices get SIGINT (the robot brings itself to rest before it exits), then SIGKILL if
   they hang; the recording is closed and the figures are computed from it.

A device process that dies is reported with the tail of its log; the robot sees its
liveliness go and stops by itself.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from tqdm import tqdm

from cellctl.bus import clock
from cellctl.bus.keys import key
from cellctl.bus.messages import Command, RigEvent, RobotMode, TaskPoint
from cellctl.bus.session import Bus, DeviceWatcher
from cellctl.cell.choices import OperatorChoices
from cellctl.cell.config import CellFile
from cellctl.cell.recorder import CellRecorder
from cellctl.cell.report import TipTrace, figures, read_run, rig_summaries, tip_trace
from cellctl.devices.robot_core import OPERATOR_STOP, PAUSED
from cellctl.devices.runner import BACKGROUND
from cellctl.devices.streams import COMMAND, MODE, OUTCOME, TASK
from cellctl.errors import CellctlError
from cellctl.robots import load_arm

logger = logging.getLogger("cellctl.cell")

UP_TIMEOUT = 30.0  # [s] for every device's token to appear (imports + model building)
START_TIMEOUT = 20.0  # [s] from all devices up to the robot running
REST_TIMEOUT = 5.0  # [s] for the robot to come to rest once asked
EXIT_TIMEOUT = 8.0  # [s] for a device to exit after SIGINT, then SIGKILL
HOLD_RECORD_S = 0.3  # [s] recorded after the robot came to rest, so the hold is on file
SUMMARY_WAIT = 1.0  # [s] for a rig's summary to arrive once its process has exited 0


class DeviceProcess:
    def __init__(self, kind: str, args: list[str], log_path: Path) -> None:
        self.kind = kind
        self.log_path = log_path
        self._log: IO[bytes] = log_path.open("wb")
        # --supervisor: this process, named rather than left to the device to read as its
        # parent, which would miss a daemon killed while the device was still importing.
        command = [sys.executable, "-m", "cellctl.devices", kind, *args]
        self.process = subprocess.Popen(
            [*command, "--supervisor", str(os.getpid())],
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )

    def alive(self) -> bool:
        return self.process.poll() is None

    def log_tail(self, lines: int = 12) -> str:
        if not self._log.closed:
            self._log.flush()
        text = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join(text[-lines:])

    def stop(self) -> int:
        if self.alive():
            self.process.send_signal(signal.SIGINT)  # the device reaches a safe state, then exits
            try:
                self.process.wait(EXIT_TIMEOUT)
            except subprocess.TimeoutExpired:
                logger.error("%s did not exit %.0f s after SIGINT; killed", self.kind, EXIT_TIMEOUT)
                self.process.kill()
                self.process.wait()
        self._log.close()
        return self.process.returncode


@dataclass
class PhaseControl:
    """What a fault injector (a test) can reach while a phase runs."""

    bus: Bus
    cell: str
    processes: dict[str, DeviceProcess]
    watch: _RobotWatch
    elapsed: float = 0.0  # [s] since every device came up

    @property
    def mode(self) -> str:
        return self.watch.mode.mode if self.watch.mode else "starting"


Faults = Callable[[PhaseControl], None]


@dataclass
class PhaseResult:
    name: str
    figures: dict[str, Any]
    ended_by: str
    trace: TipTrace
    exit_codes: dict[str, int] = field(default_factory=dict)


class _RobotWatch:
    """The robot's mode and task progress, and each rig's trials and why it ended (its
    summary's `stopped`, empty when it ran all its trials), as the bus tells them."""

    def __init__(self) -> None:
        self.mode: RobotMode | None = None
        self.pen_down_seconds = 0.0
        self.trials: dict[str, int] = {}  # rig: outcome events so far
        self.stopped: dict[str, str] = {}  # rig: why its summary says it stopped ("" if not)
        self._last_pen: float | None = None
        self.changed = threading.Event()

    def on_mode(self, message: RobotMode) -> None:
        if self.mode is None or (message.mode, message.reason) != (
            self.mode.mode,
            self.mode.reason,
        ):
            logger.info("robot %s%s", message.mode, f": {message.reason}" if message.reason else "")
        self.mode = message
        self.changed.set()

    def on_task(self, message: TaskPoint) -> None:
        if message.pen_down and self._last_pen is not None:
            self.pen_down_seconds += message.stamp - self._last_pen
        self._last_pen = message.stamp if message.pen_down else None

    def on_outcome(self, topic: str, message: RigEvent) -> None:
        rig = topic.split("/")[2]
        self.trials[rig] = self.trials.get(rig, 0) + 1
        if message.event == "summary":
            self.stopped[rig] = _stop_reason(message.detail)
            self.changed.set()


def _stop_reason(detail: str) -> str:
    """A rig summary's `stopped` (why an e-stop or a stop command ended it early), or ""."""
    try:
        summary = json.loads(detail)
    except ValueError:
        return ""
    stopped = summary.get("stopped") if isinstance(summary, dict) else None
    return stopped if isinstance(stopped, str) else ""


def _wait(predicate: Callable[[], bool], timeout: float, poll: float = 0.02) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(poll)
    return True


def run_phase(
    cell: CellFile,
    name: str,
    run_dir: Path,
    *,
    use_correction: bool,
    duration: float | None,
    progress: bool,
    interrupted: threading.Event,
    faults: Faults | None = None,
    rig_time_scale: float = 1.0,
    keep_up: bool = False,
) -> PhaseResult:
    """One run of the cell; `faults(control)`, called every 20–50 ms, lets tests inject
    failures while it runs. Rigs whose table sets no `time_scale` run at `rig_time_scale`.
    `keep_up` (an operator watches): the task's end, a pause or an operator's stop leave the
    cell up for the next task the operator chooses; Ctrl-C, the duration or a safety stop end
    it."""
    recording = run_dir / f"{cell.name}-{name}.mcap"
    processes: dict[str, DeviceProcess] = {}
    watch = _RobotWatch()
    ended_by = "?"
    with Bus(cell.bus.daemon()) as bus:
        recorder = CellRecorder(bus, cell.name, recording)
        choices = OperatorChoices(bus, cell) if cell.arm is not None else None
        try:
            devices = bus.watch_devices(cell.name)
            bus.subscribe(key(cell.name, "robot", MODE), RobotMode, watch.on_mode)
            bus.subscribe(key(cell.name, "robot", TASK), TaskPoint, watch.on_task)
            bus.subscribe_keyed(f"cellctl/{cell.name}/*/{OUTCOME}", RigEvent, watch.on_outcome)
            commands = bus.publisher(key(cell.name, "daemon", COMMAND), Command)
            # The rigs start, and are waited for, before the robot cell's devices: their imports
            # and set-up would otherwise take the cores while the robot's loops begin.
            rigs = [k for k in cell.devices if k in cell.rigs]
            for group in (rigs, [k for k in cell.devices if k not in cell.rigs]):
                for kind in group:
                    index = cell.devices.index(kind) + 1
                    config = cell.device_config(kind, use_correction=use_correction)
                    args = ["--cell", cell.name]
                    if kind in cell.rigs:
                        config.setdefault("time_scale", rig_time_scale)
                        if cell.arm is not None:  # a simulated rig yields the cores to the robot
                            args += ["--nice", str(BACKGROUND)]
                    args += ["--config", json.dumps(config), *cell.bus.device_args(index)]
                    processes[kind] = DeviceProcess(kind, args, run_dir / f"{name}-{kind}.log")
                for kind in group:
                    _wait_up(kind, processes[kind], devices)
            logger.info("%s: every device up: %s", name, ", ".join(sorted(processes)))
            control = PhaseControl(bus, cell.name, processes, watch)
            ended_by = _supervise(
                cell,
                control,
                commands=commands,
                duration=duration,
                progress=progress,
                interrupted=interrupted,
                faults=faults,
                keep_up=keep_up,
            )
            time.sleep(HOLD_RECORD_S)
        finally:
            if choices is not None:
                choices.close()
            codes = {kind: p.stop() for kind, p in reversed(processes.items())}
            recorder.close()
    for kind, code in codes.items():
        if code not in (0, -9) and not (kind in processes and ended_by.startswith(f"{kind} ")):
            logger.warning("%s exited with %s:\n%s", kind, code, processes[kind].log_tail())
    result: dict[str, Any] = {}
    trace = TipTrace.empty()
    if cell.arm is not None:
        record = read_run(recording, cell.name)
        trace = tip_trace(load_arm(cell.robot), record, cell.X_BW)
        result = figures(record, trace, recording)
    else:
        result["recording"] = str(recording)
    result.update(rig_summaries(recording, cell.name, cell.rigs))
    result["rejected_messages"] = recorder.rejected
    return PhaseResult(name, result, ended_by, trace, codes)


def _wait_up(kind: str, process: DeviceProcess, devices: DeviceWatcher) -> None:
    """Until the device's liveliness token is up; CellctlError if it died or hung first."""
    up_or_dead = lambda: kind in devices.alive() or not process.alive()  # noqa: E731
    if not _wait(up_or_dead, UP_TIMEOUT):
        raise CellctlError(f"device {kind} did not come up in {UP_TIMEOUT:.0f} s")
    if not process.alive() and process.process.returncode != 0:
        raise CellctlError(
            f"device {kind} exited with code {process.process.returncode} "
            f"before coming up:\n{process.log_tail()}"
        )


class _RigExits:
    """Which rigs are still to finish, looked at once per supervise loop and never waited on.

    A rig finishes when its process has exited 0 and its summary (sent before the exit) has
    arrived, or SUMMARY_WAIT after the exit without one. Until then it counts as running: the
    loop goes on seeing Ctrl-C, the duration and the other devices, where waiting for the
    summary inline had held it for up to SUMMARY_WAIT."""

    def __init__(self, cell: CellFile, processes: dict[str, DeviceProcess], watch: _RobotWatch):
        self.running = set(cell.rigs)  # rigs not yet finished (the exited-0 awaiting summaries)
        self._names = {rig: str(table.get("name", rig)) for rig, table in cell.rigs.items()}
        self._processes, self._watch = processes, watch
        self._exited_at: dict[str, float] = {}  # [s] cell clock, rig: when it exited 0

    def poll(self, now: float) -> tuple[str | None, dict[str, str]]:
        """(why the phase must end: a rig process that failed, or None; the rigs that finished
        now, each with why its summary says it stopped, "" when it ran every trial)."""
        finished: dict[str, str] = {}
        for rig in sorted(self.running):
            if rig not in self._exited_at:
                code = self._processes[rig].process.poll()
                if code is None:
                    continue
                if code != 0:
                    return f"{rig} process exited ({code})", finished
                self._exited_at[rig] = now  # it left in a safe state: trials done, or stopped
            name = self._names[rig]
            if name in self._watch.stopped or now - self._exited_at[rig] >= SUMMARY_WAIT:
                self.running.discard(rig)
                finished[rig] = self._watch.stopped.get(name, "")
        return None, finished


def _supervise(
    cell: CellFile,
    control: PhaseControl,
    *,
    commands: Any,
    duration: float | None,
    progress: bool,
    interrupted: threading.Event,
    faults: Faults | None,
    keep_up: bool = False,
) -> str:
    """Watch the phase until the robot is done and every rig has finished its trials (the task
    done), or something ends it early; then return why it ended."""
    processes, watch = control.processes, control.watch
    has_arm = cell.arm is not None
    exits = _RigExits(cell, processes, watch)
    rigs = exits.running
    started = clock.now()
    unit = "s drawn" if has_arm else "trials"
    bar = tqdm(total=None, desc=f"{cell.name}", unit=unit, disable=not progress, leave=False)
    asked_stop: str | None = None
    asked_at = 0.0
    has_run = False  # the robot has left `starting` once (a new task brings it back there)
    rig_stopped: str | None = None  # a rig that ended early, stopped by someone but the daemon
    try:
        while True:
            now = clock.now()
            elapsed = now - started
            control.elapsed = elapsed
            if faults is not None:
                faults(control)
            mode = watch.mode.mode if watch.mode else "starting"
            has_run = has_run or mode != "starting"
            if progress:
                bar.n = round(watch.pen_down_seconds, 1) if has_arm else sum(watch.trials.values())
                bar.set_postfix_str(mode if has_arm else ", ".join(sorted(rigs)), refresh=True)
            failed, finished = exits.poll(now)
            if failed is not None:
                return failed
            for rig, reason in finished.items():
                if reason and asked_stop is None and rig_stopped is None:
                    rig_stopped = f"{rig} stopped: {reason}"
            robot_at_rest = not has_arm or mode in ("done", "holding")
            if has_arm and mode == "holding":
                reason = watch.mode.reason if watch.mode else ""
                held = (PAUSED, OPERATOR_STOP) if keep_up else (PAUSED,)
                if reason not in held and asked_stop is None:
                    return f"safety stop: {reason}"
                # held by an operator: the run goes on until resumed, stopped or out of time
            if has_arm and mode != "done" and not processes["robot"].alive():
                return f"robot process exited ({processes['robot'].process.returncode})"
            if asked_stop is None:
                if (not has_arm or (mode == "done" and not keep_up)) and not rigs:
                    return rig_stopped or "task done"
                if interrupted.is_set():
                    asked_stop = "interrupted (Ctrl-C)"
                elif duration is not None and elapsed >= duration:
                    asked_stop = f"duration {duration:g} s reached"
                elif has_arm and not has_run and elapsed > START_TIMEOUT:
                    asked_stop = f"the robot did not start in {START_TIMEOUT:.0f} s"
                if asked_stop is not None:
                    logger.info("stopping the cell: %s", asked_stop)
                    # the why in `source`: a rig's summary says "stop command from <source>"
                    source = f"daemon: {asked_stop}"
                    commands.put(Command(stamp=now, action="stop", source=source))
                    asked_at = now
            else:
                if (robot_at_rest or mode == "starting") and not rigs:
                    return asked_stop
                if now - asked_at > REST_TIMEOUT:
                    waiting = (["the robot"] if not robot_at_rest else []) + sorted(rigs)
                    return f"{asked_stop}; {', '.join(waiting)} not at rest in {REST_TIMEOUT:.0f} s"
            watch.changed.wait(0.05)
            watch.changed.clear()
    finally:
        bar.close()
