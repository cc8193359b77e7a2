"""The rig's serial protocol (thesis section 9.2), pure: commands, replies and the log line.

Commands, one per line (LF; a CR before it is ignored), as the thesis lists them:

| command | meaning |
|---|---|
| `L` | logging on/off (toggles) |
| `swup=x` | swing-up law x: 1 full energy, 2 pendulum energy, 3 sign based |
| `stab=x` | stabiliser x: 1 PID, 2 LQG, 3 SMC |
| `1` / `0` | control on / off |
| `r` | reset the encoders and the EKF |

The thesis does not print its replies or its log string; this is the layout chosen here. Each
command is answered by one line, `OK <command>` or `ERR <command>: <reason>`. With logging on,
every 5 ms loop writes one line (figure 9.2, step 4):

    D,<k>,<t_ms>,<x_mm>,<theta_rad>,<xhat_mm>,<thetahat_rad>,<xdot_mps>,<thetadot_radps>,<setpoint>,<mode>

k the loop count since boot; t_ms the loop's time [ms]; x_mm the cart's encoder reading [mm]
from the left end stop (where `r` zeroes it, as Joint.cpp reports in mm), theta_rad the
pendulum's (π hanging, at `r`); the hats the EKF's estimates; setpoint the DAC integer
(current = setpoint · 0.0056605 A); mode 0 off, 1 swinging up, 2 stabilising.
"""

from __future__ import annotations

import math
import re
from typing import NamedTuple

from .errors import PendulumArduinoError, PendulumProtocolError

SWING_UP_CODES = {"full_energy": 1, "pendulum_energy": 2, "sign_based": 3}
STABILISER_CODES = {"pid": 1, "lqg": 2, "smc": 3}
AMPS_PER_SETPOINT = 0.0056605  # appendix A, eq. A.2
LOOP_PERIOD = 0.005  # [s]
BAUD = 115200
_FIELDS = (
    "tag", "k", "t_ms", "x_mm", "theta_rad", "xhat_mm", "thetahat_rad", "xdot_mps",
    "thetadot_radps", "setpoint", "mode",
)  # fmt: skip
_INTEGER_FIELDS = {"k", "setpoint", "mode"}
_INTEGER = re.compile(r"-?[0-9]{1,12}", re.ASCII)
_DECIMAL = re.compile(r"-?[0-9]{1,12}(\.[0-9]{1,12})?([eE][-+]?[0-9]{1,3})?", re.ASCII)


class LogRecord(NamedTuple):
    """One loop's log line, SI units; positions as the firmware has them (x from the left stop)."""

    k: int  # loop count
    t: float  # [s]
    x: float  # [m] cart reading, from the left end stop
    theta: float  # [rad] pendulum reading
    x_hat: float  # [m]
    theta_hat: float  # [rad]
    x_dot_hat: float  # [m/s]
    theta_dot_hat: float  # [rad/s]
    setpoint: int  # DAC integer
    mode: int  # 0 off, 1 swing-up, 2 stabilise

    @property
    def current(self) -> float:
        """[A] the commanded motor current."""
        return self.setpoint * AMPS_PER_SETPOINT


def format_log_line(r: LogRecord) -> bytes:
    return (
        f"D,{r.k},{r.t * 1e3:.1f},{r.x * 1e3:.3f},{r.theta:.5f},{r.x_hat * 1e3:.3f},"
        f"{r.theta_hat:.5f},{r.x_dot_hat:.4f},{r.theta_dot_hat:.4f},{r.setpoint},{r.mode}\r\n"
    ).encode("ascii")


def parse_log_line(line: str) -> LogRecord:
    """The record of a log line (CR LF stripped); PendulumProtocolError naming the line and the
    field otherwise."""
    parts = line.split(",")
    if len(parts) != len(_FIELDS):
        raise PendulumProtocolError(line, "length", f"{len(parts)} fields, expected {len(_FIELDS)}")
    if parts[0] != "D":
        raise PendulumProtocolError(line, "tag", f"{parts[0]!r} is not 'D'")
    values: dict[str, float | int] = {}
    for name, text in zip(_FIELDS[1:], parts[1:], strict=True):
        # The firmware prints plain decimals; Python's own parsing would also take "inf",
        # "nan", "1_000", spaces and non-ASCII digits, none of which the rig sends.
        integer = name in _INTEGER_FIELDS
        if not (_INTEGER if integer else _DECIMAL).fullmatch(text):
            kind = "an integer" if integer else "a decimal number"
            raise PendulumProtocolError(line, name, f"{text!r} is not {kind}")
        values[name] = int(text) if integer else float(text)
        if not math.isfinite(values[name]):  # 1e999: digits past the float range
            raise PendulumProtocolError(line, name, f"{text!r} is out of range")
    if values["mode"] not in (0, 1, 2):
        raise PendulumProtocolError(line, "mode", f"{values['mode']} is not 0, 1 or 2")
    return LogRecord(
        k=int(values["k"]),
        t=values["t_ms"] * 1e-3,
        x=values["x_mm"] * 1e-3,
        theta=float(values["theta_rad"]),
        x_hat=values["xhat_mm"] * 1e-3,
        theta_hat=float(values["thetahat_rad"]),
        x_dot_hat=float(values["xdot_mps"]),
        theta_dot_hat=float(values["thetadot_radps"]),
        setpoint=int(values["setpoint"]),
        mode=int(values["mode"]),
    )


def swing_up_command(name: str) -> str:
    try:
        return f"swup={SWING_UP_CODES[name]}"
    except KeyError:
        raise PendulumArduinoError(
            f"swing-up {name!r} unknown; choose from {', '.join(SWING_UP_CODES)}"
        ) from None


def stabiliser_command(name: str) -> str:
    try:
        return f"stab={STABILISER_CODES[name]}"
    except KeyError:
        raise PendulumArduinoError(
            f"stabiliser {name!r} unknown; choose from {', '.join(STABILISER_CODES)}"
        ) from None


def parse_reply(line: str) -> tuple[bool, str, str]:
    """(ok, command, reason) of a reply line; PendulumProtocolError if it is not one."""
    if line.startswith("OK "):
        return True, line[3:], ""
    if line.startswith("ERR "):
        command, _, reason = line[4:].partition(": ")
        return False, command, reason
    raise PendulumProtocolError(line, "reply", "neither 'OK <command>' nor 'ERR <command>: …'")
