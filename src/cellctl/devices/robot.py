"""The robot device, simulated: the arm plant and PD servo drawing a workpiece-frame task on the
tracked palette, with its safety stops built in.

Inputs: the tracker's `pose` stream (X_SR), `estop` from anyone in the cell, `command` (start,
pause, resume, stop), and the liveliness of the devices it depends on. Outputs: `joints`
(measured q, commanded τ, setpoint), `task` (the reference tip point in P, pen state) at
`publish_hz`, `palette_estimate` (X_BP̂) at a tenth of that, and `mode` on every change and
once a second.

Safety (each leads to a controlled stop, then hold; `mode` carries the reason):
- the tracker stream is stale: no sample arrived for `stale_periods` tracker periods, or the
  newest stamp is older than that plus the latency budget (checked every servo tick);
- a device the robot depends on withdrew its liveliness token (its process died);
- an `EStop` message on any device's `estop` stream;
- the task cannot be followed (an unreachable target, a refused setpoint).
Joint, speed and torque limits are enforced in the servo itself. Malformed messages are
rejected by the bus layer and never reach the core.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

from cellctl.bus import clock
from cellctl.bus.keys import key
from cellctl.bus.messages import (
    Command,
    EStop,
    JointState,
    Notice,
    PoseSample,
    RobotMode,
    TaskPoint,
    TaskSource,
)
from cellctl.bus.session import Bus, DeviceEvent, Publisher
from cellctl.bus.watchdog import StreamWatchdog
from cellctl.control.arm_loop import ArmLoopConfig
from cellctl.devices.robot_config import RobotDeviceConfig
from cellctl.devices.robot_core import OPERATOR_STOP, RobotCore, TaskPath, default_home
from cellctl.devices.streams import (
    COMMAND,
    ESTOP,
    JOINTS,
    MODE,
    NOTICE,
    PALETTE_ESTIMATE,
    POSE,
    TASK,
    TASK_LOAD,
    pose_matrix,
    pose_message,
)
from cellctl.errors import CellctlError
from cellctl.robots import load_arm

logger = logging.getLogger("cellctl.devices.robot")

MODE_PERIOD = 1.0  # [s] between repeated mode messages
ON_TIME_S = 0.003  # [s] a tick run within this of its time is on time
GRACE_S = 0.001  # [s] the bus's callbacks are let run this long before a stale-tracker stop
LATE_WARNING_S = 0.01  # [s] behind the wall clock: logged (the plant then catches up in bulk)


def load_task_path(path: str) -> TaskPath:
    from cellctl.tasks import load_task

    return load_task(Path(path)).timed()


class RobotDevice:
    """A simulated arm on the bus."""

    def __init__(self, config: RobotDeviceConfig, task: TaskPath | None = None) -> None:
        self.config = c = config
        self.name = c.name
        arm = load_arm(c.robot)
        X_BS, correct = c.X_BS, None
        if c.calibration:
            from cellctl.calibration import load_calibration

            calibration = load_calibration(Path(c.calibration))
            X_BS = calibration.X_BS
            if c.use_correction and calibration.correction is not None:
                correct = calibration.correction.correct
        self.core = RobotCore(
            arm,
            task if task is not None else load_task_path(c.task),
            X_BS=X_BS,
            X_RP=c.X_RP,
            q_home=default_home(arm),
            loop=ArmLoopConfig(
                rate_hz=c.rate_hz,
                setpoint_rate_hz=c.setpoint_rate_hz,
                bandwidth_hz=c.bandwidth_hz,
            ),
            correct=correct,
        )
        self.period = self.core.dt
        self._publish_every = max(1, round(c.setpoint_rate_hz / c.publish_hz))
        self._samples: deque[tuple[float, PoseSample]] = deque()  # (arrival, sample)
        period = 1.0 / c.tracker_rate_hz
        self._watchdog = StreamWatchdog(
            f"{c.tracker}/{POSE}", period, n_periods=c.stale_periods, latency=c.tracker_latency_s
        )
        self.late_ticks = 0
        self._late_since: float | None = None  # [s] wall time the ticks began running late
        self._events: deque[str] = deque()  # stop reasons from bus threads
        self._commands: deque[Command] = deque()
        self._new_tasks: deque[tuple[str, TaskPath]] = deque()  # (name, path) parsed off-loop
        self._lock = threading.Lock()
        self._t = 0.0
        self._ticks = 0
        self._last_mode: tuple[str, str] | None = None
        self._next_mode = 0.0
        self._pub: dict[str, Publisher[Any]] = {}
        self._seen_up: set[str] = set()

    # -- bus side (callbacks run on zenoh's subscriber threads) -----------------------------
    def attach(self, bus: Bus, cell: str, now: float) -> None:
        c = self.config
        self._pub = {
            JOINTS: bus.publisher(key(cell, self.name, JOINTS), JointState),
            TASK: bus.publisher(key(cell, self.name, TASK), TaskPoint),
            MODE: bus.publisher(key(cell, self.name, MODE), RobotMode),
            PALETTE_ESTIMATE: bus.publisher(key(cell, self.name, PALETTE_ESTIMATE), PoseSample),
            NOTICE: bus.publisher(key(cell, self.name, NOTICE), Notice),
        }
        bus.subscribe(key(cell, c.tracker, POSE), PoseSample, self._on_pose)
        bus.subscribe(f"cellctl/{cell}/*/{ESTOP}", EStop, self._on_estop)
        bus.subscribe(f"cellctl/{cell}/*/{COMMAND}", Command, self._on_command)
        bus.subscribe(key(cell, "daemon", TASK_LOAD), TaskSource, self._on_task_load)
        bus.watch_devices(cell, self._on_device)
        self._t = now
        if c.autostart:
            self.core.start()

    def _on_pose(self, message: PoseSample) -> None:
        self._samples.append((clock.now(), message))

    def _on_estop(self, message: EStop) -> None:
        self._events.append(f"e-stop: {message.reason}")

    def _on_command(self, message: Command) -> None:
        self._commands.append(message)

    def _on_task_load(self, message: TaskSource) -> None:
        """A task the daemon checked: parsed and timed here, on the bus's thread, so the
        servo loop only swaps it in."""
        from cellctl.tasks import TaskText, task_from_text

        text = TaskText(message.name, message.toml, message.svg, message.svg_file)
        try:
            path = task_from_text(text).timed()
        except CellctlError as error:
            self._notice(f"task {message.name!r} refused: {error}", message.name, refused=True)
            return
        self._new_tasks.append((message.name, path))

    def _notice(self, text: str, task: str, *, refused: bool = False) -> None:
        (logger.warning if refused else logger.info)("%s", text)
        self._pub[NOTICE].put(Notice(stamp=clock.now(), text=text, refused=refused, task=task))

    def _on_device(self, event: DeviceEvent) -> None:
        if event.device not in self.config.depends_on:
            return
        if event.up:
            self._seen_up.add(event.device)
        elif event.device in self._seen_up:
            self._events.append(f"device {event.device} down (its liveliness token is gone)")

    # -- the loop ---------------------------------------------------------------------------
    def update(self, now: float) -> None:
        behind = now - self._t
        if behind > LATE_WARNING_S:
            self.late_ticks += 1
            if self.late_ticks <= 5 or self.late_ticks % 100 == 0:
                logger.warning("%.1f ms behind the clock (#%d)", 1e3 * behind, self.late_ticks)
        while self._t + self.period <= now:  # the plant keeps pace with the wall clock
            self._t += self.period
            self._tick(self._t)

    def _tick(self, t: float) -> None:
        core = self.core
        while self._samples and self._samples[0][0] <= t:
            arrival, sample = self._samples.popleft()
            self._watchdog.feed(sample.stamp, arrival)
            core.tracker_sample(sample.stamp, pose_matrix(sample))
        while self._events:
            core.stop(self._events.popleft())
        while self._commands:
            self._command(self._commands.popleft())
        while self._new_tasks:
            name, path = self._new_tasks.popleft()
            refused = core.load_task(path)
            if refused:
                self._notice(f"task {name!r} refused: {refused}", name, refused=True)
            else:
                self._notice(f"drawing task {name!r} next", name)
        if core.mode == "running":
            stale = self._tracker_stale(t)
            if stale:
                core.stop(f"tracker stale: {stale}")
        tick = core.tick(t)
        self._ticks += 1
        if self._ticks % self._publish_every == 0:
            self._publish(tick)
        self._publish_mode(t)

    def _tracker_stale(self, t: float) -> str:
        """Why the tracker stream is stale at tick time t ("" if it is not). Before it says so,
        this thread sleeps GRACE_S: a sample that came while the loop held the GIL is queued
        by then, and one fresh by both of the watchdog's measures (arrived within its limit of
        now, stamped within its stamp limit) takes the verdict back — not one that arrived
        late with an old stamp, or a tracker re-sending old data would never stop the robot."""
        verdict = self._staleness(t)
        if not verdict:
            return ""
        time.sleep(GRACE_S)
        if self._samples:
            arrival, newest = self._samples[-1]
            if not self._watchdog.judge(arrival, newest.stamp, clock.now()).stale:
                return ""
        return verdict

    def _staleness(self, t: float) -> str:
        """The verdict on the samples queued so far.

        A tick run late, catching up after this process itself was held off the CPU, cannot
        judge the tracker at its own time: the samples that came meanwhile wait behind it on the
        GIL, their arrival stamped late. It is judged on ticks run on time; and if the ticks
        have been late for longer than the stale limit, on the wall clock against the newest
        sample that has arrived at all, fed or still queued — a starved robot still stops on
        a tracker that has really gone quiet. How long the ticks have been late is wall time
        too: a catch-up runs many ticks a millisecond, and counted in tick time it used to
        reach the limit before the samples that had come meanwhile got the GIL (a stop on
        "no sample for 26.9 ms" in a full test run, the robot 10 ms behind just before)."""
        now = clock.now()
        if now - t < ON_TIME_S:
            self._late_since = None
            health = self._watchdog.check(t)
            return health.reason if health.stale else ""
        if self._late_since is None:
            self._late_since = now
        if now - self._late_since <= self._watchdog.limit:
            return ""
        health = self._watchdog.check(now)
        queued = now - self._samples[-1][0] if self._samples else math.inf
        age = min(health.arrival_age, queued)
        if age > self._watchdog.limit:
            return f"no sample arrived for {1e3 * age:.1f} ms (judged late, on the wall clock)"
        return ""

    def _command(self, command: Command) -> None:
        action = command.action
        if action == "speed":
            self.core.set_speed(command.value)
        elif action == "start":
            self.core.start()
        elif action == "pause":
            self.core.pause()
        elif action == "resume":
            self.core.resume()
        else:
            self.core.stop(OPERATOR_STOP if action == "stop" else f"{action} asked")

    def _publish(self, tick: Any) -> None:
        arm = tick.arm
        self._pub[JOINTS].put(
            JointState(
                stamp=tick.t,
                q=tuple(arm.q_measured.tolist()),
                tau=tuple(arm.servo.tau.tolist()),
                q_ref=tuple(arm.setpoint.q.tolist()),
                v_ref=tuple(arm.setpoint.v.tolist()),
            )
        )
        p = tick.reference.p_P
        self._pub[TASK].put(
            TaskPoint(
                stamp=tick.t,
                p_P=(float(p[0]), float(p[1]), float(p[2])),
                pen_down=tick.drawing,
            )
        )
        if self._ticks % (10 * self._publish_every) == 0 and self.core.estimator.last_stamp:
            self._pub[PALETTE_ESTIMATE].put(pose_message(tick.t, self.core.X_BP(tick.t), "B", "P"))

    def _publish_mode(self, t: float) -> None:
        state = (self.core.mode, self.core.reason)
        if state != self._last_mode or t >= self._next_mode:
            self._pub[MODE].put(RobotMode(stamp=t, mode=state[0], reason=state[1]))
            self._last_mode, self._next_mode = state, t + MODE_PERIOD

    def finished(self) -> bool:
        return False  # done means holding at rest until the cell lets it go

    def shutdown(self, now: float) -> bool:
        """Asked to leave: bring the arm to rest first."""
        self.core.stop("shutdown asked")
        self.update(now)
        return self.core.mode in ("holding", "done", "starting")
