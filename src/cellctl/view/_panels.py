"""The side panel: the e-stop on top (outside every tab, so it never scrolls or folds away),
the robot's mode, then tabs for device status, the tip-error plot, controls and the scene."""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import viser
import viser.uplot

from cellctl.bus.messages import SPEED_RANGE
from cellctl.errors import CellctlError
from cellctl.geometry import Array
from cellctl.tasks import TaskText, svg_task, task_from_text, task_text
from cellctl.view._picture import DeviceRow, Picture
from cellctl.view._rigs import rig_line
from cellctl.view._scene import CellScene

logger = logging.getLogger("cellctl.view")

ESTOP_LABEL = "E-STOP"
ACTIONS = ("start", "pause", "resume", "stop")  # the operator commands, in panel order
PLOT_WINDOW_S = 10.0  # [s] of tip error shown
PLOT_POINTS = 500  # the plot's series is thinned to about this many points
STATUS_PERIOD_S = 0.5  # [s] between status table refreshes
PLOT_PERIOD_S = 0.2  # [s] between plot refreshes


def _fmt(value: float | None, spec: str, unit: str = "") -> str:
    return "—" if value is None else f"{value:{spec}}{unit}"


def status_table(rows: list[DeviceRow]) -> str:
    """The device status as a markdown table."""
    if not rows:
        return "*no device seen yet*"
    lines = ["| device | alive | rate | last sample |", "|---|---|---|---|"]
    for row in rows:
        alive = {True: "**up**", False: "**DOWN**", None: "—"}[row.alive]
        if row.finished and row.alive is not True:
            alive = "done"  # exited after its summary: not the DOWN of a crash
        age = "—" if row.age_s is None else f"{row.age_s * 1e3:.0f} ms ago"
        if row.age_s is not None and row.age_s >= 1.0:
            age = f"{row.age_s:.1f} s ago"
        lines.append(f"| {row.device} | {alive} | {_fmt(row.rate_hz, '.0f', ' Hz')} | {age} |")
    return "\n".join(lines)


def mode_line(picture: Picture) -> str:
    if not picture.mode:
        return "**robot:** *no mode seen yet*"
    reason = f" — {picture.reason}" if picture.reason else ""
    return f"**robot:** {picture.mode}{reason}"


class Panels:
    """The GUI. `on_estop` and `on_command` (live cells) wire the buttons; `replay` (a
    recording) adds the play/pause button, the time scrubber and the speed choice."""

    def __init__(
        self,
        server: viser.ViserServer,
        scene: CellScene,
        *,
        title: str,
        on_estop: Callable[[str], None] | None = None,
        on_command: Callable[[str, str], None] | None = None,
        on_speed: Callable[[float, str], None] | None = None,
        on_task: Callable[[TaskText, str], None] | None = None,
        tasks: Mapping[str, Path] | None = None,
        on_motion: Callable[[str, Mapping[str, Any], str], None] | None = None,
        motions: Mapping[str, Mapping[str, Any]] | None = None,
        duration: float | None = None,
    ) -> None:
        gui = server.gui
        gui.configure_theme(control_width="medium", show_share_button=False)
        gui.main_panel.dock_right()  # docked, not floating over the scene
        self.estop: Any = None
        if on_estop is not None:
            # The E-STOP alone has an icon: viser reads each icon out of a zip of 4,285 of them
            # (20–40 ms apiece), in the daemon, while the browser loads the page on the same cores.
            self.estop = gui.add_button(
                ESTOP_LABEL, color="red", icon=viser.Icon.HAND_STOP, hint="stop the robot now"
            )
            self.estop.on_click(lambda e: on_estop(f"e-stop pressed in the viewer ({_who(e)})"))
        self.title = gui.add_markdown(f"**{title}**")
        self.mode = gui.add_markdown(mode_line(Picture(t=0.0)))
        tabs = gui.add_tab_group()
        with tabs.add_tab("Status"):
            self.status = gui.add_markdown(status_table([]))
            self.rigs = gui.add_markdown("")
        with tabs.add_tab("Tip error"):
            self.plot = gui.add_uplot(
                data=(np.array([-PLOT_WINDOW_S, 0.0]), np.array([np.nan, np.nan])),
                series=(
                    viser.uplot.Series(label="t [s]"),
                    viser.uplot.Series(label="tip error [mm]", stroke="#c0392b", width=1.5),
                ),
                scales={
                    "x": viser.uplot.Scale(time=False, auto=False, range=(-PLOT_WINDOW_S, 0.0))
                },
                title="tip error, pen down [mm]",
                aspect=1.6,
            )
            self.plot_note = gui.add_markdown("")
        self.buttons: dict[str, Any] = {}
        self.notice: Any = None  # the operator's choices' answers (live cells with task choice)
        self.play: Any = None
        self.time: Any = None
        self.speed: Any = None
        if on_command is not None:
            with tabs.add_tab("Control"):
                for action in ACTIONS:
                    button = gui.add_button(action.capitalize())
                    button.on_click(_command(on_command, action))
                    self.buttons[action] = button
                self.task_speed: Any = None
                if on_speed is not None:
                    low, high = SPEED_RANGE
                    self.task_speed = gui.add_slider(
                        "task speed", min=low, max=high, step=0.05, initial_value=high
                    )
                    slider = self.task_speed
                    slider.on_update(lambda e: on_speed(float(slider.value), f"viewer ({_who(e)})"))
                if on_task is not None:
                    self._add_task_choice(gui, on_task, dict(tasks or {}))
                if on_motion is not None and motions:
                    names = tuple(motions)
                    self.motion_menu = gui.add_dropdown(
                        "palette motion", names, initial_value=names[0]
                    )
                    self.move = gui.add_button("Move the palette so")
                    self.move.on_click(
                        lambda e: on_motion(
                            str(self.motion_menu.value),
                            motions[str(self.motion_menu.value)],
                            f"viewer ({_who(e)})",
                        )
                    )
        if duration is not None:
            with tabs.add_tab("Replay"):
                self.play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
                self.time = gui.add_slider(
                    "time [s]", min=0.0, max=max(duration, 0.01), step=0.01, initial_value=0.0
                )
                self.speed = gui.add_dropdown(
                    "speed", ("0.25", "0.5", "1", "2", "4"), initial_value="1"
                )
        with tabs.add_tab("Scene"):
            self.joint_frames = gui.add_checkbox("joint frames", False)
            self.joint_frames.on_update(lambda _: scene.show_joint_frames(self.joint_frames.value))
            self.estimate = gui.add_checkbox("estimated palette", True)
            self.estimate.on_update(lambda _: setattr(scene, "estimate_shown", self.estimate.value))
            self.tracker = gui.add_checkbox("tracker frames", True)
            self.tracker.on_update(lambda _: _show_tracker(scene, self.tracker.value))
            self.path = gui.add_checkbox("task path", True)
            self.path.on_update(lambda _: setattr(scene.path, "visible", self.path.value))
            self.clear_ink = gui.add_button("Clear the ink")
        self._status_text = ""
        self._next_status = 0.0
        self._next_plot = 0.0
        self._scene = scene
        self._sent: dict[str, list[Array]] = {}  # task name: its strokes, sent, not yet taken
        self._notice_stamp = -1.0

    def _add_task_choice(
        self, gui: Any, on_task: Callable[[TaskText, str], None], tasks: dict[str, Path]
    ) -> None:
        """The task to draw next: one of the cell's task files, or an uploaded SVG. The daemon
        checks it over the palette's motion before the robot sees it; the answer shows below."""
        self._tasks = tasks
        self._on_task = on_task
        self.task_menu: Any = None
        if tasks:
            self.task_menu = gui.add_dropdown("task", tuple(tasks), initial_value=next(iter(tasks)))
            self.draw_task = gui.add_button("Draw this task next")
            self.draw_task.on_click(lambda e: self._send_file(str(self.task_menu.value), e))
        self.upload = gui.add_upload_button("Upload an SVG as a task", mime_type="image/svg+xml")
        self.upload.on_upload(self._send_upload)
        self.notice = gui.add_markdown("")

    def _send_file(self, name: str, event: Any) -> None:
        try:
            self.send_task(task_text(self._tasks[name]), f"viewer ({_who(event)})")
        except CellctlError as error:
            self.notice.content = f"**refused:** {error}"

    def _send_upload(self, event: Any) -> None:
        upload = self.upload.value
        name = Path(upload.name).stem or "upload"
        try:
            text = svg_task(name, upload.content.decode("utf-8"))
            self.send_task(text, f"viewer ({_who(event)}, upload {upload.name})")
        except (CellctlError, UnicodeDecodeError) as error:
            self.notice.content = f"**refused:** {upload.name}: {error}"

    def send_task(self, text: TaskText, source: str) -> None:
        """Parse the task here first (a bad file is refused on the page), then send it."""
        strokes = task_from_text(text).timed().pen_down_strokes(spacing=1e-3)
        self._sent[text.name] = strokes
        self._on_task(text, source)
        self.notice.content = f"task **{text.name}** sent; the daemon checks it…"

    def update(self, picture: Picture, now: float) -> None:
        """Refresh the text and the plot (each at its own, slower, period)."""
        self._follow_notices(picture)
        mode = mode_line(picture)
        if mode != self.mode.content:
            self.mode.content = mode
        if now >= self._next_status:
            self._next_status = now + STATUS_PERIOD_S
            text = status_table(picture.devices)
            if text != self._status_text:
                self._status_text = self.status.content = text
            rigs = "\n\n".join(rig_line(d, v) for d, v in sorted(picture.rigs.items()))
            if rigs != self.rigs.content:
                self.rigs.content = rigs
        if now >= self._next_plot:
            self._next_plot = now + PLOT_PERIOD_S
            self._update_plot(picture)

    def _follow_notices(self, picture: Picture) -> None:
        """Show the newest notice; once the robot takes a task this page sent, draw its path."""
        if not picture.notices or self.notice is None:
            return
        device, newest = max(picture.notices.items(), key=lambda item: item[1].stamp)
        if newest.stamp <= self._notice_stamp:
            return
        self._notice_stamp = newest.stamp
        self.notice.content = f"**{device}:** {newest.text}"
        taken = device == "robot" and not newest.refused and newest.task in self._sent
        if taken:
            self._scene.set_task(self._sent.pop(newest.task))

    def _update_plot(self, picture: Picture) -> None:
        t, e = picture.error_t, picture.error_mm
        keep = t >= picture.t - PLOT_WINDOW_S
        t, e = t[keep] - picture.t, e[keep]
        if len(t) > PLOT_POINTS:
            step = int(np.ceil(len(t) / PLOT_POINTS))
            t, e = t[::step], e[::step]
        if len(t) < 2:
            t, e = np.array([-PLOT_WINDOW_S, 0.0]), np.array([np.nan, np.nan])
        self.plot.data = (t, e)
        against = "the true palette" if picture.error_truth else "the estimated palette"
        note = (
            f"now {e[-1]:.3f} mm, max {np.nanmax(e):.3f} mm in view (against {against})"
            if np.isfinite(e).any()
            else "*the pen has not been down in the last 10 s*"
        )
        if note != self.plot_note.content:
            self.plot_note.content = note


def _who(event: Any) -> str:
    return f"client {event.client_id}" if event.client_id is not None else "server"


def _command(on_command: Callable[[str, str], None], action: str) -> Callable[[Any], None]:
    return lambda event: on_command(action, f"viewer ({_who(event)})")


def _show_tracker(scene: CellScene, shown: bool) -> None:
    scene.source.visible = shown and scene.X_BS is not None
    scene.receiver_shown = shown
