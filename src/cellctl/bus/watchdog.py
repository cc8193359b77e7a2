"""Stale-stream watchdogs.

A stream with expected period T is stale once `n_periods`·T passes without a fresh sample,
judged two ways, either of which suffices:

- by arrival: the time since the last sample arrived here (the publisher or its link stopped);
- by stamp: the cell-clock age of the newest sample stamp (samples still arrive but carry old
  data: a stuck sensor re-sending, or a latency that grew past the budget).

`StreamWatchdog` is the pure logic (feed it, ask it; any clock, so tests run on a virtual one).
`WatchdogMonitor` checks a set of them on a thread every `poll` seconds and reports each
transition, so staleness is reported at most ``n_periods·T + poll`` after the last fresh sample.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Sequence
from typing import NamedTuple

from cellctl.bus.clock import now as cell_now
from cellctl.errors import ConfigError

logger = logging.getLogger("cellctl.bus.watchdog")


class Health(NamedTuple):
    """A stream's freshness at one instant."""

    stale: bool
    reason: str  # why stale, or "fresh"
    arrival_age: float  # [s] since the last sample arrived (since start if none yet)
    stamp_age: float  # [s] cell-clock age of the newest stamp (inf if none yet)


class StreamWatchdog:
    """Freshness of one stream with expected `period` [s]; stale after `n_periods` periods."""

    def __init__(
        self,
        name: str,
        period: float,
        *,
        n_periods: float = 3.0,
        latency: float = 0.0,
        clock: Callable[[], float] = cell_now,
    ) -> None:
        if not (math.isfinite(period) and period > 0.0):
            raise ConfigError(f"watchdog {name!r}: period={period!r} must be a positive time [s]")
        if not (math.isfinite(n_periods) and n_periods >= 1.0):
            raise ConfigError(f"watchdog {name!r}: n_periods={n_periods!r} must be ≥ 1")
        self.name = name
        self.period = period  # [s]
        self.n_periods = n_periods
        self.limit = n_periods * period  # [s] arrival age beyond which the stream is stale
        # [s] stamp age beyond which it is stale: a sample is already `latency` old on arrival
        self.stamp_limit = self.limit + latency
        self.samples = 0
        self.out_of_order = 0  # samples whose stamp was older than the newest seen
        self._clock = clock
        self._lock = threading.Lock()
        self._started = clock()
        self._last_arrival: float | None = None
        self._newest_stamp: float | None = None

    def feed(self, stamp: float, arrival: float | None = None) -> None:
        """Record a sample stamped `stamp` [s] that arrived at `arrival` [s] (default: now)."""
        at = self._clock() if arrival is None else arrival
        with self._lock:
            self.samples += 1
            self._last_arrival = at
            if self._newest_stamp is not None and stamp < self._newest_stamp:
                self.out_of_order += 1
            else:
                self._newest_stamp = stamp

    def check(self, now: float | None = None) -> Health:
        """The stream's health at `now` [s] (default: the clock's now)."""
        t = self._clock() if now is None else now
        with self._lock:
            last_arrival, newest_stamp = self._last_arrival, self._newest_stamp
        if last_arrival is None or newest_stamp is None:
            age = t - self._started
            stale = age > self.limit
            reason = f"no sample in {age:.3f} s since start" if stale else "fresh"
            return Health(stale, reason, age, math.inf)
        return self.judge(last_arrival, newest_stamp, t)

    def judge(self, arrival: float, stamp: float, now: float) -> Health:
        """The health at `now` [s] of this stream, had its last sample arrived at `arrival` [s]
        and its newest been stamped `stamp` [s] (`check` on what was fed; a caller holding a
        sample not fed yet may ask about that one)."""
        arrival_age = now - arrival
        stamp_age = now - stamp
        limit = f"{self.limit * 1e3:.1f} ms ({self.n_periods:g} periods)"
        if arrival_age > self.limit:
            reason = f"no sample arrived for {arrival_age * 1e3:.1f} ms > {limit}"
        elif stamp_age > self.stamp_limit:
            budget = f"{self.stamp_limit * 1e3:.1f} ms ({self.n_periods:g} periods + latency)"
            reason = f"newest stamp is {stamp_age * 1e3:.1f} ms old > {budget}"
        else:
            return Health(False, "fresh", arrival_age, stamp_age)
        return Health(True, reason, arrival_age, stamp_age)


class WatchdogMonitor:
    """Checks watchdogs every `poll` [s] on its own thread; calls `on_stale(watchdog, health)` on
    each fresh→stale transition and `on_fresh` on stale→fresh. Stop with `stop` or ``with``."""

    def __init__(
        self,
        watchdogs: Sequence[StreamWatchdog],
        *,
        on_stale: Callable[[StreamWatchdog, Health], None],
        on_fresh: Callable[[StreamWatchdog, Health], None] | None = None,
        poll: float | None = None,
    ) -> None:
        if not watchdogs:
            raise ConfigError("WatchdogMonitor: give at least one watchdog")
        self.watchdogs = tuple(watchdogs)
        self.poll = poll if poll is not None else min(w.period for w in watchdogs) / 4.0  # [s]
        if not (math.isfinite(self.poll) and self.poll > 0.0):
            raise ConfigError(f"WatchdogMonitor: poll={self.poll!r} must be a positive time [s]")
        self._on_stale = on_stale
        self._on_fresh = on_fresh
        self._stale = dict.fromkeys(self.watchdogs, False)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cellctl-watchdog", daemon=True)

    def bound(self, watchdog: StreamWatchdog) -> float:
        """[s] the latest, after its last fresh sample, that `watchdog` going stale is reported."""
        return watchdog.limit + self.poll

    def start(self) -> WatchdogMonitor:
        self._thread.start()
        return self

    def __enter__(self) -> WatchdogMonitor:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()

    def stop(self, timeout: float = 1.0) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

    def is_stale(self, watchdog: StreamWatchdog) -> bool:
        return self._stale[watchdog]

    def _run(self) -> None:
        while not self._stop.wait(self.poll):
            for watchdog in self.watchdogs:
                health = watchdog.check()
                if health.stale == self._stale[watchdog]:
                    continue
                self._stale[watchdog] = health.stale
                callback = self._on_stale if health.stale else self._on_fresh
                if health.stale:
                    logger.warning("stream %s stale: %s", watchdog.name, health.reason)
                if callback is not None:
                    try:
                        callback(watchdog, health)
                    except Exception:
                        logger.exception("watchdog %s: callback raised", watchdog.name)
