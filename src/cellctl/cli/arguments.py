"""Argument types and checks the commands share.

A number given on the command line is checked by argparse, so that a NaN, an infinity, a zero
or a negative value is refused with the option's name (`argument --laps: 'nan' is not
finite`) instead of a traceback deep in the work. `check_budget` refuses up front a run whose
size is absurd (a billion levels, a nanosecond sample period), which would otherwise hang or
run out of memory after a silent wait.
"""

from __future__ import annotations

import argparse
import math

from cellctl.errors import ConfigError

# Servo ticks of the arm one command may simulate (demo ellipse, demo fixtureless, bench
# servo): the seed's 10 kHz for 2 laps is 80,000; at 11,000 ticks a second (IK and ruckig every
# tick) 2e7 is half an hour. `demo ellipse --laps 1e6` had asked for 30 GiB.
MAX_SERVO_TICKS = 2e7


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def finite_float(text: str) -> float:
    """A finite number: a NaN or an infinity would only come back as NaN or fail deep in the
    work (a joint angle, a release position, a level)."""
    value = _number(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0: a rate, a duration, a gain, a count of laps."""
    value = finite_float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be > 0")
    return value


def nonnegative_float(text: str) -> float:
    """A finite number ≥ 0: a magnitude that may be zero (a kick, a resolution, a speed)."""
    value = finite_float(text)
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be ≥ 0")
    return value


def positive_limit(text: str) -> float:
    """A limit > 0 that may be `inf` (no limit); NaN is refused, not read as no limit."""
    value = _number(text)
    if math.isnan(value) or not value > 0.0:
        raise argparse.ArgumentTypeError(f"{text!r}: a limit must be > 0 (inf: none)")
    return value


def positive_int(text: str) -> int:
    """A whole number ≥ 1: a count of calls, targets, plant steps per sample."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be ≥ 1")
    return value


def _port(text: str, highest: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 1 <= value <= highest:
        raise argparse.ArgumentTypeError(f"{text}: {what} is 1 to {highest}")
    return value


def http_port(text: str) -> int:
    """A TCP port a page is served on, 1 to 65535 (a port out of range failed in the web
    server's own thread, and the command hung)."""
    return _port(text, 65535, "a port")


def base_port(text: str) -> int:
    """A cell's bus base port, 1 to 65000, as [bus].port: device i listens on port + i."""
    return _port(text, 65000, "a base port")


def check_budget(amount: float, limit: float, unit: str, what: str, advice: str) -> None:
    """Refuse a run of `amount` `unit` (plant steps, servo ticks) above `limit`: `what` says
    how the amount comes about ("34 levels × 4,250 samples × 5 substeps"), `advice` names the
    options that shrink it."""
    if not amount <= limit:
        raise ConfigError(f"{what} = {amount:.3g} {unit}, above the limit of {limit:.3g}; {advice}")
