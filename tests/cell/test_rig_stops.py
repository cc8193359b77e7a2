"""A rig stopped by an e-stop ends the run saying so: the rig's process exits 0 (it left in a
safe state), and the daemon had counted that as its trials done — "ended by task done", exit 0
and, for the pendulum, every target met after an e-stop during the hold."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from tests.ports import free_port_block

from cellctl.bus.keys import key
from cellctl.bus.messages import Command, EStop, RigEvent
from cellctl.cell.config import load_cell
from cellctl.cell.daemon import PhaseControl, _RobotWatch, _supervise
from cellctl.cell.run import RunOptions, run_cell
from cellctl.devices.streams import ESTOP

ROOT = Path(__file__).resolve().parents[2]
PENDULUM = """
[cell]
name = "pendulum-estop"

[pendulum]
swing_ups = ["pendulum_energy"]
stabilisers = ["lqg"]
hold_s = 30.0
tip_mass_changes = [0.0]
"""


def estop_after_first_trial(rig: str) -> Any:
    """Press the e-stop once the rig has reported its first trial (the pendulum: during the
    LQG hold that follows the swing-up)."""
    sent: list[bool] = []

    def faults(control: PhaseControl) -> None:
        if not sent and control.watch.trials.get(rig, 0) >= 1:
            estop = control.bus.publisher(key(control.cell, "test", ESTOP), EStop)
            estop.put(EStop(stamp=1.0, reason="test pressed the e-stop"))
            sent.append(True)

    return faults


@pytest.mark.parametrize("rig", ["pendulum", "juggler"])
def test_an_estopped_rig_ends_the_run_stopped_not_task_done(tmp_path: Path, rig: str) -> None:
    if rig == "pendulum":
        path = tmp_path / "pendulum.toml"
        path.write_text(PENDULUM)
        cell = load_cell(path)
    else:
        cell = load_cell(ROOT / "cells" / "juggler.toml").with_rig_settings(rig, throws=50)
    cell = cell.with_port(free_port_block())
    options = RunOptions(run_dir=tmp_path, progress=False)
    report = run_cell(cell, options, faults=estop_after_first_trial(rig))
    assert report["ended_by"] == f"{rig} stopped: estop: test pressed the e-stop", report
    section = report[rig]
    assert section["stopped"] == "estop: test pressed the e-stop"
    assert section["stopped_early"] is True
    if rig == "pendulum":
        assert (section["trials_run"], section["trials_planned"]) == (1, 2)
        assert section["targets_met"] is False
        assert section["cases"]["nominal"]["targets"]["hold_30s_mse_no_rail"] is False


def test_a_rig_stopped_by_the_daemon_says_why(tmp_path: Path) -> None:
    """The daemon's stop (here --duration; Ctrl-C alike) reached the rig as "stop command from
    daemon", without the reason; its summary now carries it, and nothing is claimed met.

    The rig runs at the wall clock's pace (time_scale 1), so at the stop its campaign is a few
    seconds into the first swing-up on any machine, however fast or loaded (a rig-only run
    otherwise goes as fast as the CPU allows, and a fast one could finish the campaign before
    the stop); and the stop comes 3 s after the devices are up, leaving a loaded machine time
    to have the rig listening for it."""
    path = tmp_path / "pendulum.toml"
    path.write_text(PENDULUM.replace("[pendulum]\n", "[pendulum]\ntime_scale = 1.0\n"))
    cell = load_cell(path).with_port(free_port_block())
    report = run_cell(cell, RunOptions(run_dir=tmp_path, progress=False, duration=3.0))
    assert report["ended_by"] == "duration 3 s reached", report
    section = report["pendulum"]
    assert section["stopped"] == "stop command from daemon: duration 3 s reached"
    assert section["stopped_early"] is True and section["targets_met"] is False


class _Commands:
    """The daemon's command publisher, kept in a list."""

    def __init__(self) -> None:
        self.sent: list[Command] = []

    def put(self, command: Command) -> None:
        self.sent.append(command)


def test_a_ctrl_c_while_a_rigs_summary_is_on_its_way_is_seen(tmp_path: Path) -> None:
    """The rig's process has exited 0 and its summary has not arrived when Ctrl-C comes. The
    supervise loop had waited inline (up to a second) for the summary, then, finding none,
    counted the rig's trials done and ended the run "task done" without looking at Ctrl-C.
    It now goes on looking: the stop is sent, the summary that answers it arrives, and the run
    ends interrupted."""
    path = tmp_path / "pendulum.toml"
    path.write_text(PENDULUM)
    cell = load_cell(path)
    exited = SimpleNamespace(process=SimpleNamespace(poll=lambda: 0), alive=lambda: False)
    watch = _RobotWatch()
    control = PhaseControl(None, cell.name, {"pendulum": exited}, watch)  # type: ignore[arg-type]
    commands = _Commands()
    interrupted = threading.Event()
    interrupted.set()

    def summary_answers_the_stop(control: PhaseControl) -> None:
        if commands.sent and "pendulum" not in watch.stopped:
            stopped = f"stop command from {commands.sent[0].source}"
            watch.on_outcome(
                f"cellctl/{cell.name}/pendulum/outcome",
                RigEvent(stamp=1.0, event="summary", detail=json.dumps({"stopped": stopped})),
            )

    ended_by = _supervise(
        cell,
        control,
        commands=commands,
        duration=None,
        progress=False,
        interrupted=interrupted,
        faults=summary_answers_the_stop,
    )
    assert ended_by == "interrupted (Ctrl-C)"
    assert [c.action for c in commands.sent] == ["stop"]
