"""The pendulum Arduino driver's errors, under the package's one base."""

from __future__ import annotations

from cellctl.errors import CellctlError


class PendulumArduinoError(CellctlError):
    """The rig or its port misbehaved, or the driver was asked for something it cannot do."""


class PendulumProtocolError(PendulumArduinoError):
    """A line from the rig is malformed: the message names the line, the field and why."""

    def __init__(self, line: str, field: str, reason: str) -> None:
        super().__init__(f"malformed pendulum-rig line {line!r}: {field}: {reason}")
        self.line = line
        self.field = field
        self.reason = reason
