"""The inverted-pendulum rig's Arduino (thesis section 9.2) over its serial port.

`PendulumArduinoDriver` (commands and log records), `PendulumArduinoEmulator` (the simulated rig
and its firmware on a pseudo-terminal, for tests), `SerialCampaign` (the campaign over the
driver, which the pendulum device runs with ``driver = "pendulum_arduino"``), the pure protocol
functions and the errors. See README.md.
"""

from __future__ import annotations

from .campaign import SerialCampaign
from .driver import PendulumArduinoDriver
from .emulator import PendulumArduinoEmulator
from .errors import PendulumArduinoError, PendulumProtocolError
from .protocol import (
    STABILISER_CODES,
    SWING_UP_CODES,
    LogRecord,
    format_log_line,
    parse_log_line,
    parse_reply,
)

__all__ = [
    "STABILISER_CODES",
    "SWING_UP_CODES",
    "LogRecord",
    "PendulumArduinoDriver",
    "PendulumArduinoEmulator",
    "PendulumArduinoError",
    "PendulumProtocolError",
    "SerialCampaign",
    "format_log_line",
    "parse_log_line",
    "parse_reply",
]
