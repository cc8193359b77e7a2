"""The operator's task choice while a cell runs: a task sent by a viewer (`task_choice`, its files'
text) is checked by the daemon exactly as the cell's own task was before any motion — over the
palette's whole motion range — and only then handed to the robot (`task_load`). A refusal names
the stroke, the point and the reason on the daemon's `notice` stream; the robot never sees the
task. The check runs on a thread of its own: the daemon's supervision does not wait for it."""

from __future__ import annotations

import logging
import queue
import threading

from cellctl.bus import clock
from cellctl.bus.keys import key
from cellctl.bus.messages import Notice, TaskSource
from cellctl.bus.session import Bus
from cellctl.cell.config import CellFile
from cellctl.devices.streams import NOTICE, TASK_CHOICE, TASK_LOAD
from cellctl.errors import CellctlError
from cellctl.tasks import TaskText, task_from_text

logger = logging.getLogger("cellctl.cell")


class TaskChooser:
    def __init__(self, bus: Bus, cell: CellFile) -> None:
        self._cell = cell
        self._loads = bus.publisher(key(cell.name, "daemon", TASK_LOAD), TaskSource)
        self._notices = bus.publisher(key(cell.name, "daemon", NOTICE), Notice)
        self._queue: queue.Queue[TaskSource | None] = queue.Queue()
        self._subscription = bus.subscribe(
            f"cellctl/{cell.name}/*/{TASK_CHOICE}", TaskSource, self._queue.put
        )
        self._thread = threading.Thread(target=self._run, name="cellctl-task-choice", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        from cellctl.cell.run import check_path  # run.py imports the daemon, which imports us

        while (choice := self._queue.get()) is not None:
            try:
                text = TaskText(choice.name, choice.toml, choice.svg, choice.svg_file)
                path = task_from_text(text).timed()
                check_path(self._cell, path)
            except CellctlError as error:
                why = f"task {choice.name!r} refused before motion: {error}"
                self._notice(why, choice.name, refused=True)
                continue
            self._loads.put(choice)
            self._notice(f"task {choice.name!r} checked over the palette's motion", choice.name)

    def _notice(self, text: str, task: str, *, refused: bool = False) -> None:
        (logger.warning if refused else logger.info)("%s", text)
        self._notices.put(Notice(stamp=clock.now(), text=text, refused=refused, task=task))

    def close(self) -> None:
        self._subscription.undeclare()
        self._queue.put(None)
        self._thread.join(timeout=5.0)
