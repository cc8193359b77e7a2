"""`cellctl replay FILE.mcap`: play a recording's bus messages back onto the Zenoh bus.

Each message goes out on the topic it was recorded on, through a typed publisher of its kind,
at its original time relative to the first one, divided by `--speed`. With `--restamp` every
stamp becomes the instant it is due on the cell clock (`cellctl.bus.clock.now`), so watchdogs
and latency-compensating controllers see fresh data; without it the recorded stamps go out
unchanged. Only channels written as bus messages (`RecordingWriter.write_message`) are played.
SIGINT (Ctrl-C) or SIGTERM stop it cleanly between two messages, the bus closed.

    cellctl replay run.mcap --connect tcp/127.0.0.1:7447 --speed 2 --topics 'cellctl/demo/*'
"""

from __future__ import annotations

import argparse
import dataclasses
import fnmatch
import math
import sys
import threading
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from tqdm import tqdm

from cellctl.bus import clock
from cellctl.bus.config import BusConfig
from cellctl.bus.messages import Message, message_type
from cellctl.bus.session import Bus, Publisher
from cellctl.bus.shutdown import stop_on_signals
from cellctl.errors import ConfigError
from cellctl.recording import bus_kinds, message_counts, read_bus_messages


@dataclass(frozen=True, kw_only=True)
class ReplayConfig:
    """What to play, onto which bus, how fast."""

    path: Path  # the recording (MCAP)
    bus: BusConfig = field(default_factory=BusConfig)
    speed: float = 1.0  # [-] 2 plays twice as fast
    topics: tuple[str, ...] = ()  # shell-style patterns of the topics to play; empty: all
    restamp: bool = False  # stamps become the instants they are due on the cell clock
    wait_s: float = 2.0  # [s] wait this long for a subscriber before the first message
    progress: bool | None = None  # a progress bar on stderr; None: when it is a terminal

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and self.speed > 0.0):
            raise ConfigError(f"replay: --speed must be finite and > 0, got {self.speed}")
        if not (math.isfinite(self.wait_s) and self.wait_s >= 0.0):
            raise ConfigError(f"replay: --wait must be finite and ≥ 0 [s], got {self.wait_s}")
        if not (self.bus.listen or self.bus.connect):
            # Scouting is off, so a session with no endpoint is one nobody can reach.
            raise ConfigError(
                "replay: no --listen or --connect endpoint, so nothing could receive the "
                "messages; e.g. --listen tcp/127.0.0.1:7447, where `cellctl view "
                "cells/fixtureless.toml` connects"
            )

    def selects(self, topic: str) -> bool:
        return not self.topics or any(fnmatch.fnmatchcase(topic, p) for p in self.topics)


class ReplayResult(NamedTuple):
    """How a replay went."""

    published: int  # messages put on the bus
    total: int | None  # messages selected; None when the file has no summary to count from
    interrupted: bool  # stopped by a signal (or the stop event) before the end
    late_s: float  # [s] the most a message went out behind its schedule
    matched: bool  # a subscriber matched before the first message


class _Plan(NamedTuple):
    kinds: dict[str, str]  # topic -> kind of every topic to play; empty: not known up front
    topics: list[str] | None  # the topics to read; None: decide per message (no summary)
    total: int | None  # messages to play, if known


def _plan(config: ReplayConfig) -> _Plan:
    """What to play, from the recording's summary (a torn file has none: decided as read)."""
    kinds = bus_kinds(config.path)
    if kinds is None:
        return _Plan({}, None, None)
    chosen = {t: k for t, k in sorted(kinds.items()) if config.selects(t)}
    if not chosen:
        wanted = f" matching {' '.join(config.topics)}" if config.topics else ""
        known = ", ".join(sorted(kinds)) or "none"
        raise ConfigError(f"{config.path}: no bus-message topics{wanted}; its topics: {known}")
    counts = message_counts(config.path) or {}
    return _Plan(chosen, list(chosen), sum(counts.get(t, 0) for t in chosen))


class _Publishers:
    """One typed publisher per topic, declared up front when the kinds are known."""

    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        self.by_topic: dict[str, Publisher[Any]] = {}

    def declare(self, topic: str, kind: type[Message]) -> Publisher[Any]:
        publisher = self.by_topic.get(topic)
        if publisher is None:
            publisher = self.by_topic[topic] = self.bus.publisher(topic, kind)
        return publisher

    def wait_matched(self, timeout: float, stop: threading.Event) -> bool:
        deadline = clock.now() + timeout
        while not any(p.matched for p in self.by_topic.values()):
            if clock.now() >= deadline or stop.wait(0.005):
                return False
        return True


def replay(config: ReplayConfig, stop: threading.Event | None = None) -> ReplayResult:
    """Play the recording onto the bus; return early, cleanly, once `stop` is set."""
    stop = stop if stop is not None else threading.Event()
    plan = _plan(config)
    messages: Iterable[tuple[str, Message]] = read_bus_messages(config.path, plan.topics)
    published, late, interrupted, matched = 0, 0.0, False, False
    show = sys.stderr.isatty() if config.progress is None else config.progress
    with (
        Bus(config.bus) as bus,
        tqdm(total=plan.total, unit="msg", desc=config.path.name, disable=not show) as bar,
    ):
        publishers = _Publishers(bus)
        for topic, kind in plan.kinds.items():  # declared up front: subscribers match them early
            publishers.declare(topic, message_type(kind))
        first: float | None = None
        start = 0.0
        for topic, message in messages:
            if stop.is_set():
                interrupted = True
                break
            if plan.topics is None and not config.selects(topic):
                continue
            publisher = publishers.declare(topic, type(message))
            if first is None:  # before the first message: give subscribers time to match
                matched = publishers.wait_matched(config.wait_s, stop)
                first, start = message.stamp, clock.now()
            due = start + (message.stamp - first) / config.speed  # [s] on the cell clock
            wait = due - clock.now()
            if stop.wait(wait) if wait > 0.0 else stop.is_set():
                interrupted = True
                break
            late = max(late, clock.now() - due)
            publisher.put(dataclasses.replace(message, stamp=due) if config.restamp else message)
            published += 1
            bar.update()
    return ReplayResult(published, plan.total, interrupted, late, matched)


def register(sub: Any) -> None:
    p = sub.add_parser(
        "replay",
        help="play a recording's bus messages back onto the bus with their original timing",
        description=(__doc__ or "").split("\n\n")[1],
    )
    p.add_argument("file", type=Path, help="the recording (MCAP)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed factor (2: twice)")
    p.add_argument(
        "--connect", action="append", default=[], help="endpoint to connect to (repeatable)"
    )
    p.add_argument("--listen", action="append", default=[], help="endpoint to listen on")
    p.add_argument(
        "--topics", nargs="+", default=[], metavar="TOPIC", help="topics or patterns to play"
    )
    p.add_argument("--restamp", action="store_true", help="stamp each message when it is due")
    p.add_argument(
        "--wait", type=float, default=2.0, help="[s] wait for a subscriber before starting"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    config = ReplayConfig(
        path=args.file,
        bus=BusConfig(listen=tuple(args.listen), connect=tuple(args.connect)),
        speed=args.speed,
        topics=tuple(args.topics),
        restamp=args.restamp,
        wait_s=args.wait,
        progress=False if args.no_progress else None,
    )
    with stop_on_signals() as stop:
        result = replay(config, stop)
    of = f" of {result.total}" if result.total is not None else ""
    how = "stopped after" if result.interrupted else "replayed"
    print(
        f"{how} {result.published}{of} messages from {config.path} at {config.speed:g}× "
        f"(at most {result.late_s * 1e3:.1f} ms behind schedule)"
        + ("" if result.matched else "; no subscriber had matched when it started")
    )
    if result.published == 0 and not result.interrupted:  # a torn file with nothing intact
        print(f"cellctl: {config.path}: no bus message to replay", file=sys.stderr)
        return 1
    return 0
