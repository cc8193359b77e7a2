"""Choosing the next task and the palette's next program while the cell runs (an operator at the
viewer): the daemon checks each first — a task over the palette's motion, a program against the
task — a refusal is a notice naming the reason and the device never sees it; a task that passes
is drawn from its start once the robot is done with the last one, a program is blended into."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

from tests.ports import free_port_block

from cellctl.bus import clock
from cellctl.bus.keys import key
from cellctl.bus.messages import MotionChoice, Notice, TaskSource
from cellctl.cell.config import load_cell
from cellctl.cell.daemon import PhaseControl
from cellctl.cell.run import RunOptions, run_cell
from cellctl.devices.streams import MOTION_CHOICE, NOTICE, TASK_CHOICE
from cellctl.planning.motion_switch import BLEND_S
from cellctl.tasks import task_text

ROOT = Path(__file__).resolve().parents[2]
LINE = """name = "line"
units = "mm"

[[stroke]]
type = "line"
from = [-{half}, 0.0]
to = [{half}, 0.0]
"""


def test_chosen_tasks_and_motions_are_checked_then_run_and_bad_ones_refused(
    tmp_path: Path,
) -> None:
    first = tmp_path / "line.toml"
    first.write_text(LINE.format(half=15.0))
    cell = load_cell(ROOT / "cells" / "fixtureless.toml").with_port(free_port_block())
    cell = cell.with_calibration(tmp_path / "tracker.calibration.json").with_task(first)
    notices: list[tuple[str, Notice]] = []
    stop = threading.Event()
    sent: list[str] = []
    state: dict[str, Any] = {}

    def operator(control: PhaseControl) -> None:
        if "choices" not in state:
            state["choices"] = control.bus.publisher(
                key(control.cell, "viewer", TASK_CHOICE), TaskSource
            )
            state["motions"] = control.bus.publisher(
                key(control.cell, "viewer", MOTION_CHOICE), MotionChoice
            )
            control.bus.subscribe_keyed(
                f"cellctl/{control.cell}/*/{NOTICE}",
                Notice,
                lambda topic, n: notices.append((topic.split("/")[2], n)),
            )
        if control.mode != "done":
            return
        if not sent:  # the first task is done: ask for one the arm cannot reach
            text = task_text(ROOT / "cells" / "tasks" / "out-of-reach.toml")
            sent.append(text.name)
        elif len(sent) == 1 and any(n.refused for _, n in notices):
            sent.append("far")  # a program that carries the palette out of the arm's reach
            far = {"kind": "line", "extent": 0.4, "speed": 0.05}
            state["motions"].put(
                MotionChoice(stamp=clock.now(), name="far", motion=json.dumps(far))
            )
            return
        elif len(sent) == 2 and sum(n.refused for _, n in notices) == 2:
            sent.append("still")
            still = json.dumps({"kind": "still"})
            state["motions"].put(MotionChoice(stamp=clock.now(), name="still", motion=still))
            return
        elif len(sent) == 3 and any(
            d == "plotter" and clock.now() > n.stamp + BLEND_S for d, n in notices
        ):  # the palette still: a line drawn while the blend carries it off costs mm (not done)
            text = task_text(first)._replace(name="line2", toml=LINE.format(half=10.0))
            sent.append(text.name)
        elif len(sent) == 4 and any(n.task == "line2" for d, n in notices if d == "robot"):
            stop.set()  # the second line drawn to its end: the operator ends the run
            return
        else:
            return
        state["choices"].put(
            TaskSource(
                stamp=clock.now(), name=text.name, toml=text.toml, svg=text.svg, source="test"
            )
        )

    options = RunOptions(run_dir=tmp_path, progress=False, compare_uncorrected=False, viewing=True)
    report = run_cell(cell, options, stop, faults=operator)
    assert report["ended_by"] == "interrupted (Ctrl-C)", report
    refused = [n for d, n in notices if n.refused]
    assert len(refused) == 2 and refused[0].task == "out-of-reach"
    assert "refused before motion" in refused[0].text and "stroke" in refused[0].text
    assert "palette motion 'far' refused" in refused[1].text
    assert [n.text for d, n in notices if d == "plotter"] == [
        "palette motion 'still' from now (blended in over 2 s)"
    ]
    assert [n.task for d, n in notices if d == "robot"] == ["line2"]  # the bad one never came
    # both lines drawn (30 mm and 20 mm at 50 mm/s), calibrated, to the cell's bound
    assert report["pen_down_seconds"] > 0.9, report
    assert report["tip_error_rms_mm"] < 0.5
    assert report["final_mode"] == "done"
