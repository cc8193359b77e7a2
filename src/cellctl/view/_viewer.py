"""`Viewer`: the viser server, the scene, the panels and the thread that redraws them.

The bus never waits for the viewer: its callbacks only store (`_live`), and one thread of the
viewer's own wakes `rate_hz` times a second, takes the newest picture and sends the changes
to every browser in one atomic update. Close it explicitly (or use ``with``).
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import viser

from cellctl.bus import clock
from cellctl.bus.config import BusConfig
from cellctl.bus.keys import key
from cellctl.bus.messages import Command, EStop, MotionChoice, TaskSource
from cellctl.bus.session import Bus
from cellctl.devices.streams import COMMAND, ESTOP, MOTION_CHOICE, TASK_CHOICE
from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.robots import load_arm
from cellctl.tasks import TaskText, load_task
from cellctl.view._live import LiveCell
from cellctl.view._panels import Panels
from cellctl.view._picture import Source
from cellctl.view._recorded import Playhead, RecordedCell, Recording
from cellctl.view._scene import CellScene
from cellctl.view._server import DEFAULT_HOST, DEFAULT_PORT, serve

logger = logging.getLogger("cellctl.view")

DEFAULT_RATE_HZ = 40.0  # [Hz] scene updates; the issue asks for ≥ 30
VIEWER_DEVICE = "viewer"  # the device part of the keys the viewer publishes on


class ViewerStats(NamedTuple):
    """How the viewer has kept up."""

    updates: int  # scene updates sent since it started
    seconds: float  # [s] since it started
    rate_hz: float  # [Hz] scene updates per second over the last `window_s`
    window_s: float  # [s]
    late_max_s: float  # [s] the most an update started behind its schedule
    clients: int  # browsers connected now


class Viewer:
    """A running viewer. Its page is at `url`; `close` stops the thread, the server and what
    the viewer opened (a bus it was handed stays open)."""

    def __init__(
        self,
        server: viser.ViserServer,
        scene: CellScene,
        panels: Panels,
        source: Source,
        *,
        rate_hz: float = DEFAULT_RATE_HZ,
        closers: tuple[Callable[[], None], ...] = (),
        now: Callable[[], float] = clock.now,
        after_update: Callable[[], None] | None = None,
    ) -> None:
        if not (np.isfinite(rate_hz) and rate_hz > 0.0):
            raise ConfigError(f"viewer: rate_hz must be > 0, got {rate_hz!r}")
        self.server = server
        self.scene = scene
        self.panels = panels
        self.source = source
        self.rate_hz = rate_hz
        self._closers = closers
        self._now = now
        self._after_update = after_update
        self._stop = threading.Event()
        self._started = time.monotonic()
        self._update_times: list[float] = []
        self._late_max = 0.0
        self._closed = False
        panels.clear_ink.on_click(lambda _: source.ink.clear())
        self._thread = threading.Thread(target=self._run, name="cellctl-viewer", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        host = "localhost" if host in ("0.0.0.0", "127.0.0.1", "::") else host
        return f"http://{host}:{self.server.get_port()}"

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_at = time.monotonic()
        while not self._stop.is_set():
            try:
                now = self._now()
                picture = self.source.picture(now)
                self.scene.apply(picture, self.source.ink)
                self.panels.update(picture, now)
                if self._after_update is not None:
                    self._after_update()
            except Exception:  # the viewer must never take the cell down; log and go on
                logger.exception("viewer update failed")
            done = time.monotonic()
            self._update_times.append(done)
            if len(self._update_times) > 4 * self.rate_hz:
                del self._update_times[: len(self._update_times) // 2]
            next_at += period
            if done > next_at:  # behind: note it and start the next one now, without a burst
                self._late_max = max(self._late_max, done - next_at)
                next_at = done
            self._stop.wait(max(next_at - time.monotonic(), 0.0))

    def stats(self, window_s: float = 1.0) -> ViewerStats:
        now = time.monotonic()
        recent = [t for t in list(self._update_times) if t >= now - window_s]
        return ViewerStats(
            updates=self.scene.updates,
            seconds=now - self._started,
            rate_hz=len(recent) / window_s,
            window_s=window_s,
            late_max_s=self._late_max,
            clients=len(self.server.get_clients()),
        )

    def close(self) -> None:
        """Stop redrawing, stop the server, close what the viewer opened. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.server.stop()
        for close in self._closers:
            try:
                close()
            except Exception:
                logger.exception("viewer close: %r failed", close)

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def mesh_peer(host: str, port: int, processes: int) -> BusConfig:
    """A peer joining a cell's loopback mesh of `processes` (the daemon listening on `port`,
    device i on `port + i`): it connects to every one of them, since Zenoh peers do not route
    for each other, and listens nowhere. It keeps retrying endpoints that are not up yet, so
    it can start before the cell and outlives the daemon's phases. Its session opens at once:
    a Zenoh peer otherwise waits `scouting/delay` (0.5 s) for endpoints that, before the cell
    starts, are not up."""
    return BusConfig(
        connect=tuple(f"tcp/{host}:{port + i}" for i in range(processes)),
        extra={"scouting/delay": 0},
    )


def _task_strokes(task: str | Path | None) -> list[Array]:
    if task is None:
        return []
    return load_task(task).timed().pen_down_strokes(spacing=1e-3)


class _Controls:
    """The viewer's publishers: the e-stop and the operator commands."""

    def __init__(self, bus: Bus, cell: str) -> None:
        self.estops = bus.publisher(key(cell, VIEWER_DEVICE, ESTOP), EStop)
        self.commands = bus.publisher(key(cell, VIEWER_DEVICE, COMMAND), Command)
        self.choices = bus.publisher(key(cell, VIEWER_DEVICE, TASK_CHOICE), TaskSource)
        self.motions = bus.publisher(key(cell, VIEWER_DEVICE, MOTION_CHOICE), MotionChoice)

    def estop(self, reason: str) -> None:
        logger.warning("e-stop: %s", reason)
        self.estops.put(EStop(stamp=clock.now(), reason=reason))

    def command(self, action: str, source: str) -> None:
        logger.info("command %s from %s", action, source)
        self.commands.put(Command(stamp=clock.now(), action=action, source=source))

    def choose_task(self, text: TaskText, source: str) -> None:
        logger.info("task %r chosen by %s", text.name, source)
        self.choices.put(
            TaskSource(
                stamp=clock.now(),
                name=text.name,
                toml=text.toml,
                svg=text.svg,
                svg_file=text.svg_file,
                source=source,
            )
        )

    def choose_motion(self, name: str, motion: Mapping[str, Any], source: str) -> None:
        logger.info("palette motion %r chosen by %s", name, source)
        self.motions.put(
            MotionChoice(
                stamp=clock.now(), name=name, motion=json.dumps(dict(motion)), source=source
            )
        )

    def speed(self, value: float, source: str) -> None:
        logger.info("task speed %.2f from %s", value, source)
        self.commands.put(Command(stamp=clock.now(), action="speed", source=source, value=value))


def start_viewer(
    bus: BusConfig | Bus,
    cell: str,
    *,
    port: int = DEFAULT_PORT,
    host: str = DEFAULT_HOST,
    robot: str | Path = "crs-a255",
    X_BW: Array | None = None,
    X_BS: Array | None = None,
    task: str | Path | None = None,
    rate_hz: float = DEFAULT_RATE_HZ,
    draw_arm: bool = True,
    tasks: dict[str, Path] | None = None,
    motions: dict[str, dict[str, Any]] | None = None,
    server: viser.ViserServer | None = None,
) -> Viewer:
    """Serve the live view of `cell` at http://host:port.

    bus: a `Bus` to subscribe on (the caller keeps and closes it: the daemon passes its own), or
        a `BusConfig` for a session the viewer opens and closes (connect it to every endpoint
        of the cell's mesh: Zenoh peers do not route for each other).
    robot: the robot file (name under robots/ or path) the arm is drawn from.
    X_BW: (4, 4) the plotter frame W in the robot base B, to place the palette's true pose
        (`plotter/palette`, X_WP); without it the palette is drawn at the robot's estimate.
    X_BS: (4, 4) the tracker source S in B, where the tracker's frames are drawn.
    task: the task file whose path is drawn in the palette frame.
    draw_arm: False for a cell of rigs only (the rigs are drawn from their `rig_state`).
    tasks: the task files the operator may choose from (name: file); an uploaded SVG adds one.
    motions: the palette programs the operator may choose from (name: [plotter].motion table).
    server: one already serving (`serve`; host and port are then its own), so that a page can
        load while the caller was still reading its cell; the viewer owns it from this call
        on, and stops it if it fails.
    """
    own_bus = isinstance(bus, BusConfig)
    closers: list[Callable[[], None]] = [] if server is None else [server.stop]
    try:
        arm = load_arm(robot)
        strokes = _task_strokes(task)
        if server is None:
            server = serve(host, port)
            closers.append(server.stop)
        session = Bus(bus) if isinstance(bus, BusConfig) else bus
        if own_bus:
            closers.append(session.close)
        source = LiveCell(session, cell, arm, X_BW)
        closers.insert(0, source.close)
        controls = _Controls(session, cell)
        scene = CellScene(
            server, arm.description, task_strokes=strokes, X_BW=X_BW, X_BS=X_BS, arm=draw_arm
        )
        panels = Panels(
            server,
            scene,
            title=f"cell {cell} — live",
            on_estop=controls.estop,
            on_command=controls.command,
            on_speed=controls.speed,
            on_task=controls.choose_task,
            tasks=tasks or {},
            on_motion=controls.choose_motion,
            motions=motions or {},
        )
    except BaseException:
        for close in closers:
            close()
        raise
    closers.remove(server.stop)  # Viewer.close stops the server itself
    return Viewer(server, scene, panels, source, rate_hz=rate_hz, closers=tuple(closers))


def start_replay(
    path: str | Path,
    *,
    port: int = DEFAULT_PORT,
    host: str = DEFAULT_HOST,
    robot: str | Path = "crs-a255",
    X_BW: Array | None = None,
    X_BS: Array | None = None,
    task: str | Path | None = None,
    cell: str | None = None,
    rate_hz: float = DEFAULT_RATE_HZ,
    playing: bool = True,
    draw_arm: bool = True,
) -> Viewer:
    """Serve a recording (MCAP) at http://host:port with a time scrubber and play/pause.
    Frames and files as for `start_viewer`; `cell` picks one if the file holds several."""
    arm = load_arm(robot)
    recording = Recording(Path(path), arm, X_BW, cell)
    playhead = Playhead(recording.duration, playing=playing)
    source = RecordedCell(recording, playhead)
    server = serve(host, port)
    try:
        scene = CellScene(
            server,
            arm.description,
            task_strokes=_task_strokes(task),
            X_BW=X_BW,
            X_BS=X_BS,
            arm=draw_arm,
        )
        panels = Panels(
            server,
            scene,
            title=f"cell {recording.cell} — replay of {Path(path).name}",
            duration=recording.duration,
        )
        scrubber = _Scrubber(panels, playhead)
    except BaseException:
        server.stop()
        raise
    return Viewer(
        server,
        scene,
        panels,
        source,
        rate_hz=rate_hz,
        now=time.monotonic,
        after_update=scrubber.follow,
    )


class _Scrubber:
    """The replay's time slider and the playhead, kept in step both ways without a race: the
    viewer's thread moves the slider to the playhead, a person's drag moves the playhead. The
    drag's value reaches the slider before its callback runs; if the viewer's thread wrote the
    playhead's time over it in between, the callback would seek back to where the playhead
    was. So the thread writes only while the slider still shows what it last wrote."""

    def __init__(self, panels: Panels, playhead: Playhead) -> None:
        self.panels, self.playhead = panels, playhead
        self._written = float(panels.time.value)
        play, scrubber, speed = panels.play, panels.time, panels.speed
        play.on_click(self._on_play)
        scrubber.on_update(self._on_scrub)
        speed.on_update(lambda _: playhead.set_speed(float(speed.value)))

    def _on_play(self, _: object) -> None:
        playing = self.playhead.toggle()
        play = self.panels.play
        play.label = "Pause" if playing else "Play"
        play.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY

    def _on_scrub(self, event: viser.GuiEvent[viser.GuiSliderHandle[float]]) -> None:
        if event.client is not None:  # a person moved it (our own sets come with no client)
            value = float(self.panels.time.value)
            self.playhead.seek(value)
            self._written = value

    def follow(self) -> None:
        """Keep the slider on the playhead, and the play button's label once it stopped at the
        end."""
        panels, playhead = self.panels, self.playhead
        if float(panels.time.value) == self._written:  # no drag waiting for its callback
            self._written = round(playhead.t, 2)
            panels.time.value = self._written  # unchanged values are not resent
        if not playhead.playing and panels.play.label != "Play":
            panels.play.label = "Play"
            panels.play.icon = viser.Icon.PLAYER_PLAY
