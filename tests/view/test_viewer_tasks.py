"""The viewer's task choice: a task file or an uploaded SVG is parsed on the page's side first,
sent over the bus as text, and its path is drawn once the robot says it takes it."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from tests.ports import free_port_block, listening_bus

from cellctl.bus import clock
from cellctl.bus.config import BusConfig
from cellctl.bus.keys import key
from cellctl.bus.messages import Notice, TaskSource
from cellctl.errors import ConfigError
from cellctl.tasks import svg_task, task_from_text
from cellctl.view import start_viewer

ROOT = Path(__file__).resolve().parents[2]
TASKS = ROOT / "cells" / "tasks"
CELL = "taskcell"


def _wait(condition, seconds: float = 5.0) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + seconds
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.02)
    return bool(condition())


def test_an_uploaded_svg_becomes_a_task_scaled_to_the_palette() -> None:
    text = svg_task("logo", (TASKS / "logo.svg").read_text())
    points = np.vstack(task_from_text(text).timed().pen_down_strokes(spacing=1e-3))
    extent = np.ptp(points[:, :2], axis=0)
    assert max(extent) == pytest.approx(0.060, abs=1e-3)  # the larger side 60 mm
    np.testing.assert_allclose(
        (points[:, :2].min(axis=0) + points[:, :2].max(axis=0)) / 2, 0.0, atol=1e-3
    )
    with pytest.raises(ConfigError, match="task 'empty'"):
        svg_task("empty", '<svg xmlns="http://www.w3.org/2000/svg"></svg>')


def test_a_chosen_task_goes_out_as_text_and_its_path_is_drawn_once_taken() -> None:
    with listening_bus() as (bus, port):
        sent: list[TaskSource] = []
        bus.subscribe(f"cellctl/{CELL}/*/task_choice", TaskSource, sent.append)
        notices = bus.publisher(key(CELL, "robot", "notice"), Notice)
        tasks = {"ellipse": TASKS / "ellipse.toml", "logo": TASKS / "logo.toml"}
        with start_viewer(
            BusConfig.connector(port),
            CELL,
            port=free_port_block(1),
            task=tasks["ellipse"],
            tasks=tasks,
        ) as viewer:
            panels, scene = viewer.panels, viewer.scene
            assert panels.task_menu.options == ("ellipse", "logo")
            before = np.array(scene.path.points)
            time.sleep(0.5)  # the viewer's session has joined the test's
            panels._send_file("logo", type("Event", (), {"client_id": None})())
            assert _wait(lambda: len(sent) == 1)
            assert sent[0].name == "logo" and sent[0].svg_file == "logo.svg"
            assert "<svg" in sent[0].svg and sent[0].source == "viewer (server)"
            assert np.array_equal(np.array(scene.path.points), before)  # not taken yet
            notices.put(Notice(stamp=clock.now(), text="drawing task 'logo' next", task="logo"))
            assert _wait(lambda: not np.array_equal(np.array(scene.path.points), before))
            assert "drawing task 'logo' next" in panels.notice.content
