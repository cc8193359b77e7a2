"""The operator's choices while a cell runs: the next task and the palette's next program.

A viewer sends them (`task_choice`: the task files' text; `motion_choice`: the motion table).
The daemon checks each exactly as the cell's own task was checked before any motion — the task
over the palette's whole motion range — the new task against the current program, a new program
against the current task, and only then hands it on (`task_load` to the robot, `motion_load` to
the plotter). A refusal names the stroke, the point and the reason on the daemon's `notice`
stream; the device never sees it. The checks run on a thread of their own: the daemon's
supervision does not wait for them.

A program is checked over its own range; the 2 s blend into it (`planning.motion_switch`) passes
between the two programs' poses, which the check does not sample.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
from typing import Any

from cellctl.bus import clock
from cellctl.bus.keys import key
from cellctl.bus.messages import Message, MotionChoice, Notice, TaskSource
from cellctl.bus.session import Bus, Subscription
from cellctl.cell.config import CellFile
from cellctl.cell.premotion import check_path
from cellctl.devices.plotter import motion_from_mapping
from cellctl.devices.streams import MOTION_CHOICE, MOTION_LOAD, NOTICE, TASK_CHOICE, TASK_LOAD
from cellctl.errors import CellctlError
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.tasks import TaskText, TimedPath, load_task, task_from_text

logger = logging.getLogger("cellctl.cell")


class OperatorChoices:
    def __init__(self, bus: Bus, cell: CellFile) -> None:
        self._cell = cell
        self._task: TimedPath | None = None  # the task drawn now (None: the cell's, read lazily)
        self._motion: PaletteMotion = cell.motion
        self._tasks = bus.publisher(key(cell.name, "daemon", TASK_LOAD), TaskSource)
        self._motions = bus.publisher(key(cell.name, "daemon", MOTION_LOAD), MotionChoice)
        self._notices = bus.publisher(key(cell.name, "daemon", NOTICE), Notice)
        self._queue: queue.Queue[Message | None] = queue.Queue()
        self._subscriptions: list[Subscription[Any]] = [
            bus.subscribe(f"cellctl/{cell.name}/*/{TASK_CHOICE}", TaskSource, self._queue.put),
            bus.subscribe(f"cellctl/{cell.name}/*/{MOTION_CHOICE}", MotionChoice, self._queue.put),
        ]
        self._thread = threading.Thread(target=self._run, name="cellctl-choices", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while (choice := self._queue.get()) is not None:
            if isinstance(choice, TaskSource):
                self._choose_task(choice)
            elif isinstance(choice, MotionChoice):
                self._choose_motion(choice)

    def _current_task(self) -> TimedPath:
        if self._task is None:
            self._task = load_task(self._cell.task).timed()
        return self._task

    def _choose_task(self, choice: TaskSource) -> None:
        try:
            text = TaskText(choice.name, choice.toml, choice.svg, choice.svg_file)
            path = task_from_text(text).timed()
            check_path(self._cell, path, self._motion)
        except CellctlError as error:
            why = f"task {choice.name!r} refused before motion: {error}"
            self._notice(why, choice.name, refused=True)
            return
        self._task = path
        self._tasks.put(choice)
        self._notice(f"task {choice.name!r} checked over the palette's motion", choice.name)

    def _choose_motion(self, choice: MotionChoice) -> None:
        try:
            motion = motion_from_mapping(json.loads(choice.motion), f"motion {choice.name!r}")
            check_path(self._cell, self._current_task(), motion)
        except CellctlError as error:
            why = f"palette motion {choice.name!r} refused: {error}"
            self._notice(why, "", refused=True)
            return
        self._motion = motion
        self._motions.put(choice)
        self._notice(f"palette motion {choice.name!r} checked against the task", "")

    def _notice(self, text: str, task: str, *, refused: bool = False) -> None:
        (logger.warning if refused else logger.info)("%s", text)
        self._notices.put(Notice(stamp=clock.now(), text=text, refused=refused, task=task))

    def close(self) -> None:
        for subscription in self._subscriptions:
            subscription.undeclare()
        self._queue.put(None)
        self._thread.join(timeout=5.0)
