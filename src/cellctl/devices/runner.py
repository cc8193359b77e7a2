"""Running one device as its own process on the bus, paced by the wall clock.

A device is written once against a small interface (`Device`): `attach` declares its publishers
and subscriptions, `update(now)` does one period's work for the cell-clock time `now`, and
`shutdown(now)` is called every period after a stop was asked for until it says the device is
safe to leave (the robot first brings itself to rest). `run_device` owns the loop, the liveliness
token, the 1 Hz status heartbeat, the signals, and the watch on its supervisor: a device whose
supervisor (the cell daemon) dies — killed, so it could not stop its devices — stops by itself,
as on SIGINT, within SUPERVISOR_CHECK_S, instead of running on with nobody watching or
recording it.

Pacing: each period the loop sleeps until the next period's start, then calls `update` with the
current time. A late wake-up is not made up for by the runner: a device whose physics must keep
pace with the wall clock (the robot, the plotter) steps itself as many times as `now` needs.
"""

from __future__ import annotations

import logging
import math
import os
import threading
from typing import Protocol

from cellctl.bus import clock
from cellctl.bus.config import BusConfig
from cellctl.bus.keys import key
from cellctl.bus.messages import Status
from cellctl.bus.session import Bus
from cellctl.bus.shutdown import stop_on_signals
from cellctl.devices.streams import STATUS

logger = logging.getLogger("cellctl.devices")

STATUS_PERIOD = 1.0  # [s] between heartbeats
PRIORITY = -10  # nice value asked for: a device's loop keeps its period on a busy machine
REALTIME = 10  # SCHED_FIFO priority of a loop that asks for a negative nice, if permitted
BACKGROUND = 5  # nice value of a device that must yield to the others (a simulated rig)
SETUP = 5  # nice value while a device imports and builds itself, when it may return from it
SHUTDOWN_TIMEOUT = 10.0  # [s] a device that cannot reach a safe state by then is left anyway
SUPERVISOR_CHECK_S = 0.1  # [s] between looks at whether the supervisor process still lives


class Device(Protocol):
    name: str  # the device's part of the bus keys
    period: float  # [s] its loop period

    def attach(self, bus: Bus, cell: str, now: float) -> None:
        """Declare publishers and subscriptions; `now` is the cell clock at start."""

    def update(self, now: float) -> None:
        """One period's work at cell-clock time `now` [s]."""

    def finished(self) -> bool:
        """Whether the device has nothing more to do and may exit by itself."""

    def shutdown(self, now: float) -> bool:
        """Called each period once a stop is asked for; True when safe to exit."""


def run_device(
    device: Device,
    bus_config: BusConfig,
    cell: str,
    *,
    stop: threading.Event | None = None,
    duration: float | None = None,
    nice: int = PRIORITY,
    supervisor: int | None = None,
) -> int:
    """Run `device` until signalled (SIGTERM/SIGINT), `stop` is set, `duration` [s] passes, its
    `supervisor` (the pid of its parent process) is gone, or it finishes; return the exit code
    (0: left in a safe state)."""
    loop_priority(device.name, nice)
    orphaned = _SupervisorWatch(device.name, supervisor)
    with stop_on_signals() as signalled, Bus(bus_config) as bus:
        asked = stop or threading.Event()
        start = clock.now()
        device.attach(bus, cell, start)
        status = bus.publisher(key(cell, device.name, STATUS), Status)
        bus.declare_alive(cell, device.name)
        logger.info("%s: up (period %.4g s)", device.name, device.period)
        ticks, next_status = 0, start
        next_tick = start
        stopping_since: float | None = None
        while True:
            now = clock.now()
            wants_stop = (
                signalled.is_set()
                or asked.is_set()
                or (duration is not None and now - start >= duration)
                or orphaned(now)
            )
            if wants_stop and stopping_since is None:
                stopping_since = now
                logger.info("%s: stop asked; bringing the device to a safe state", device.name)
            if stopping_since is not None:
                if device.shutdown(now):
                    break
                if now - stopping_since > SHUTDOWN_TIMEOUT:
                    logger.error("%s: no safe state after %.0f s; leaving", device.name, now)
                    return 1
            else:
                device.update(now)
                if device.finished():
                    logger.info("%s: finished", device.name)
                    break
            ticks += 1
            if now >= next_status:
                elapsed = now - start
                status.put(Status(stamp=now, alive=True, rate_hz=ticks / elapsed if elapsed else 0))
                next_status += STATUS_PERIOD
            next_tick += device.period
            delay = next_tick - clock.now()
            if delay > 0.0:
                signalled.wait(delay)
            else:
                next_tick = clock.now()  # overrun: start the next period now, don't burst
        logger.info("%s: down after %d periods", device.name, ticks)
    return 0


class _SupervisorWatch:
    """Whether the device's supervisor is gone: its parent process is no longer the one it was
    started by (a process whose parent dies is handed to another). Looked at every
    SUPERVISOR_CHECK_S, not every period: one system call each time."""

    def __init__(self, name: str, supervisor: int | None) -> None:
        self.name, self.supervisor = name, supervisor
        self.next_check = -math.inf
        self.gone = False

    def __call__(self, now: float) -> bool:
        if self.supervisor is None or self.gone or now < self.next_check:
            return self.gone
        self.next_check = now + SUPERVISOR_CHECK_S
        if os.getppid() != self.supervisor:
            self.gone = True
            logger.error(
                "%s: its supervisor (pid %d) is gone; stopping, as on SIGINT",
                self.name,
                self.supervisor,
            )
        return self.gone


def setup_priority(loop_nice: int) -> None:
    """Yield the CPU while this process imports and builds its device (nice SETUP), if it has
    the privilege to come back to `loop_nice` for the loop: a device's set-up is not
    time-critical, and it should not take the cores from what already runs — the other
    devices' loops, or the operator's browser loading the viewer, whose E-STOP the cell's
    start at normal priority held back by about 1–1.5 s on two cores. Without the privilege it
    stays as it is. (On Linux the nice value is per thread, and a thread inherits its
    creator's: call this before the threads it should cover start.)"""
    if loop_nice >= SETUP:
        return
    current = os.getpriority(os.PRIO_PROCESS, 0)
    try:  # the privilege to lower the nice value, which the way back needs
        os.setpriority(os.PRIO_PROCESS, 0, min(loop_nice, current - 1))
    except OSError:
        return
    os.setpriority(os.PRIO_PROCESS, 0, SETUP)


def loop_priority(name: str, nice: int) -> None:
    """Ask the scheduler to favour this process's loop (as a real cell's control loops are).

    A loop that asks for a negative nice runs SCHED_FIFO at priority REALTIME where the process
    may: a nice value only weighs its share of the CPU, and on an EEVDF kernel (Linux ≥ 6.6) a
    nice −10 loop that wakes still waits for whatever runs — a viewer process took the servo's
    p99 period error from 0.16 to 0.9 ms, a browser to 1.5 ms; under SCHED_FIFO it stayed
    within 0–30 µs a round with both (tests/view/bench_viewer.py jitter). The loops sleep most
    of each period, and the kernel's RT throttling keeps 5 % of each core for the rest. Threads
    started afterwards (Zenoh's) inherit the policy. Without the privilege the nice value is
    asked for alone, and without that the device runs at normal priority and says so."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    except OSError as error:
        logger.info("%s: normal priority (nice %d refused: %s)", name, nice, error.strerror)
        return
    if nice < 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME))
        except (OSError, AttributeError) as error:  # AttributeError: no SCHED_FIFO here
            logger.info("%s: nice %d, not real-time (%s)", name, nice, error)
        else:
            logger.info("%s: real-time loop (SCHED_FIFO %d)", name, REALTIME)
