"""The rig's Arduino on a pseudo-terminal: the simulated cart-pole and the firmware's 5 ms loop
(`cellctl.control.pendulum_rig`) behind the serial protocol of protocol.py.

    with PendulumArduinoEmulator(speed=10.0) as rig, PendulumArduinoDriver(rig.port) as drv:
        ...

`speed` runs the loop that many times faster than the wall clock (1: the real rig's pace).
On `r` the emulator first puts the rig back where the thesis starts it — the cart against the
left stop, the pendulum hanging — as the operator does by hand before each test (section 10.1);
`reposition=False` leaves it where it is. `inject_garbage()` makes the next log line malformed.
`disturbance` puts `cellctl.dynamics.cart_pole_disturbance`'s random force and torque on the
simulated rig (off by default).
"""

from __future__ import annotations

import os
import select
import threading
import time
from types import TracebackType

from cellctl.control.pendulum_rig import SimulatedRig
from cellctl.dynamics.cart_pole import CartPoleParams
from cellctl.dynamics.cart_pole_disturbance import CartPoleDisturbance
from drivers.serial_tty import make_raw

from .errors import PendulumArduinoError
from .protocol import (
    BAUD,
    LOOP_PERIOD,
    STABILISER_CODES,
    SWING_UP_CODES,
    LogRecord,
    format_log_line,
)

OUTPUT_QUEUE = 65536  # [bytes] unsent output kept (some 4 s of log lines at the real pace)
_SWING_UPS = {str(v): k for k, v in SWING_UP_CODES.items()}
_STABILISERS = {str(v): k for k, v in STABILISER_CODES.items()}


class PendulumArduinoEmulator:
    def __init__(
        self,
        truth: CartPoleParams | None = None,
        *,
        speed: float = 1.0,
        reposition: bool = True,
        disturbance: CartPoleDisturbance | None = None,
    ) -> None:
        if not speed > 0.0:
            raise PendulumArduinoError(f"emulator speed must be > 0, got {speed!r}")
        self.truth = truth or CartPoleParams()
        self.rig = SimulatedRig(self.truth, CartPoleParams(), disturbance=disturbance)
        self.rig.start_hanging_at_left()
        self.speed = speed
        self.reposition = reposition
        self.logging = False
        self.commands: list[str] = []
        self._k = 0
        self._garbage = 0
        self._lock = threading.Lock()
        self._master, self._slave = os.openpty()
        make_raw(self._slave, BAUD)
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._failure: BaseException | None = None
        self._input = bytearray()
        self._output = bytearray()  # sent as the pty takes it
        self.lines_dropped = 0  # lines that found the output queue full

    def __enter__(self) -> PendulumArduinoEmulator:
        self._thread = threading.Thread(target=self._run, name="pendulum-emulator", daemon=True)
        self._thread.start()
        return self

    def __exit__(
        self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
            os.close(self._master)
            os.close(self._slave)
        if self._failure is not None:
            raise PendulumArduinoError(f"the emulator failed: {self._failure!r}")

    def inject_garbage(self, count: int = 1) -> None:
        with self._lock:
            self._garbage += count

    def _run(self) -> None:
        try:
            start = time.monotonic()
            while not self._stop.is_set():
                due = start + (self._k + 1) * LOOP_PERIOD / self.speed
                ready, _, _ = select.select(
                    [self._master], [], [], max(0.0, due - time.monotonic())
                )
                if ready:
                    self._receive()
                self._flush()
                if time.monotonic() >= due:
                    self._loop()
        except BaseException as e:  # surfaced by close()
            self._failure = e

    def _receive(self) -> None:
        try:
            self._input += os.read(self._master, 4096)
        except (BlockingIOError, OSError):
            return
        while (end := self._input.find(b"\n")) >= 0:
            command = bytes(self._input[:end]).decode("ascii", "replace").strip()
            del self._input[: end + 1]
            if command:
                self._execute(command)

    def _reply(self, text: str) -> None:
        self._write((text + "\r\n").encode("ascii", "replace"))

    def _write(self, data: bytes) -> None:
        """Queue one whole line and send what the pty takes. A line that does not fit in the
        queue is dropped whole (counted in `lines_dropped`): a host that stops reading loses
        lines, never half of one, so a reply cannot be spliced into a torn log line."""
        if len(self._output) + len(data) <= OUTPUT_QUEUE:
            self._output += data
        else:
            self.lines_dropped += 1
        self._flush()

    def _flush(self) -> None:
        if not self._output:
            return
        try:
            n = os.write(self._master, self._output)
        except BlockingIOError:
            return
        del self._output[:n]

    def _execute(self, command: str) -> None:
        self.commands.append(command)
        rig = self.rig
        if command == "L":
            self.logging = not self.logging
        elif command in ("1", "0"):
            rig.enable(command == "1")
        elif command == "r":
            if self.reposition:
                rig.start_hanging_at_left()
            else:
                rig.reset_encoders()
        elif command.startswith("swup=") and command[5:] in _SWING_UPS:
            rig.select(swing_up=_SWING_UPS[command[5:]])
        elif command.startswith("stab=") and command[5:] in _STABILISERS:
            rig.select(stabiliser=_STABILISERS[command[5:]])
        else:
            self._reply(f"ERR {command}: unknown command")
            return
        self._reply(f"OK {command}")

    def _loop(self) -> None:
        s = self.rig.loop_step()
        self._k += 1
        if not self.logging:
            return
        z = s.out.estimate.state
        left = self.truth.half_rail  # the reading's zero is the left stop
        line = format_log_line(
            LogRecord(
                self._k, self._k * LOOP_PERIOD, s.x_meas + left, s.theta_meas, z.x + left,
                z.theta, z.x_dot, z.theta_dot, s.out.setpoint, int(s.out.mode),
            )
        )  # fmt: skip
        with self._lock:
            if self._garbage:
                self._garbage -= 1
                line = line.replace(b",", b";", 2)
        self._write(line)
