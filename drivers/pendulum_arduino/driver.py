"""The rig's Arduino over its serial port: commands answered by OK/ERR, log lines as records.

    with PendulumArduinoDriver("/dev/ttyACM0") as rig:
        rig.select(swing_up="pendulum_energy", stabiliser="lqg")
        rig.reset(); rig.set_logging(True); rig.enable(True)
        for record in rig.records(timeout=0.01): ...

A malformed line is not passed on: it is logged with the line and the field that failed, counted
in `malformed`, and kept in `last_error` (a PendulumProtocolError naming the line).
"""

from __future__ import annotations

import logging
import time
from collections import deque
from types import TracebackType

from .errors import PendulumArduinoError, PendulumProtocolError
from .protocol import (
    BAUD,
    LogRecord,
    parse_log_line,
    parse_reply,
    stabiliser_command,
    swing_up_command,
)
from .serial_port import LinePort

logger = logging.getLogger("cellctl.drivers.pendulum_arduino")
REPLY_TIMEOUT = 1.0  # [s]


class PendulumArduinoDriver:
    def __init__(self, port: str, *, baud: int = BAUD) -> None:
        self._port = LinePort(port, baud)
        self._records: deque[LogRecord] = deque()
        self.logging = False
        self.malformed = 0
        self.last_error: PendulumProtocolError | None = None

    def __enter__(self) -> PendulumArduinoDriver:
        return self

    def __exit__(
        self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Control off (best effort), then close the port."""
        try:
            self.command("0")
        except PendulumArduinoError as error:
            logger.warning("control off at close failed: %s", error)
        self._port.close()

    def command(self, text: str) -> None:
        """Send one command and wait for its reply; PendulumArduinoError on ERR or silence."""
        self._port.write_line(text)
        deadline = time.monotonic() + REPLY_TIMEOUT
        while time.monotonic() < deadline:
            for line in self._port.read_lines(0.02):
                if line.startswith("D"):
                    self._take(line)
                    continue
                try:
                    ok, command, reason = parse_reply(line)
                except PendulumProtocolError as error:
                    self._reject(error)
                    continue
                if command != text:
                    continue  # a late reply to an earlier command
                if not ok:
                    raise PendulumArduinoError(f"the rig refused {text!r}: {reason}")
                return
        raise PendulumArduinoError(f"no reply to {text!r} within {REPLY_TIMEOUT} s")

    def select(self, *, swing_up: str | None = None, stabiliser: str | None = None) -> None:
        if swing_up is not None:
            self.command(swing_up_command(swing_up))
        if stabiliser is not None:
            self.command(stabiliser_command(stabiliser))

    def enable(self, on: bool) -> None:
        self.command("1" if on else "0")

    def reset(self) -> None:
        self.command("r")

    def set_logging(self, on: bool) -> None:
        if on != self.logging:
            self.command("L")  # the firmware toggles
            self.logging = on

    def records(self, timeout: float = 0.0) -> list[LogRecord]:
        """The log records that arrived, waiting up to `timeout` [s] for the first."""
        for line in self._port.read_lines(timeout):
            if line.startswith("OK ") or line.startswith("ERR "):
                continue
            self._take(line)
        out = list(self._records)
        self._records.clear()
        return out

    def _take(self, line: str) -> None:
        try:
            self._records.append(parse_log_line(line))
        except PendulumProtocolError as error:
            self._reject(error)

    def _reject(self, error: PendulumProtocolError) -> None:
        self.malformed += 1
        self.last_error = error
        logger.warning("%s", error)
