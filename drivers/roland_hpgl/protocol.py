"""HP-GL as a Roland-style (RD-GL I) or HP 7470A-class plotter speaks it over RS-232: pure.

Encoding turns SI positions [m] into plotter units (0.025 mm each, 40 per mm) and refuses, before
anything is sent, what the plotter would reject or clip. Decoding turns the plotter's ASCII answers
(each ended by the output terminator, CR by default) into typed values, and names the bytes it got
when they are not in the documented form. Nothing here touches a port or a clock.

Sources (reference manuals, see README.md): the HP 7470A Interfacing and Programming Manual (OA,
OS, OE, OF, OI, VS, ESC.O), Roland's DXY-1100/1200/1300 Command Reference Manual (RD-GL I, ESC.B,
ESC.O, ESC.I/ESC.N Xon/Xoff), and Roland/HP-compatible tables of the ESC.E codes.
"""

from __future__ import annotations

import enum
import math
import re
from dataclasses import dataclass
from typing import NamedTuple, TypeVar

from .errors import HpglError, HpglRangeError, HpglResponseError

# --- units -----------------------------------------------------------------------------------

UNITS_PER_MM = 40  # plotter units per millimetre (0.025 mm per unit; what OF reports: "40,40")
UNITS_PER_M = 40_000  # [1/m]
M_PER_UNIT = 1.0 / UNITS_PER_M  # [m]

HPGL_INT_MIN = -32_768  # the numeric range of an HP-GL integer parameter
HPGL_INT_MAX = 32_767

# VS: pen-down velocity in cm/s, set in steps of 0.38 cm/s up to 38.1 cm/s (HP 7470A).
VS_STEP_M_S = 0.0038  # [m/s]
VS_MAX_M_S = 0.381  # [m/s], also the HP 7470A's default and its pen-up speed
VS_PARAM_LIMIT_CM_S = 128.0  # a VS parameter at or beyond this (or negative) is error 3

TERMINATOR = b"\r"  # the default output terminator (ESC.M can change it; this driver does not)
ESC = b"\x1b"
XON = 0x11  # DC1
XOFF = 0x13  # DC3

# --- instructions ----------------------------------------------------------------------------

INITIALIZE = b"IN;"
PEN_UP = b"PU;"
PEN_DOWN = b"PD;"
OUTPUT_ACTUAL = b"OA;"  # -> "x,y,pen"
OUTPUT_STATUS = b"OS;"  # -> status byte, decimal
OUTPUT_ERROR = b"OE;"  # -> HP-GL error number
OUTPUT_IDENTIFICATION = b"OI;"  # -> model string
OUTPUT_FACTORS = b"OF;"  # -> "40,40" units per mm

# Device-control sequences: handled by the plotter's interface as they arrive, ahead of the buffer.
BUFFER_SPACE = ESC + b".B"  # -> free bytes in the input buffer
BUFFER_SIZE = ESC + b".L"  # -> logical size of the input buffer
EXTENDED_STATUS = ESC + b".O"  # -> extended status word
EXTENDED_ERROR = ESC + b".E"  # -> RS-232 (I/O) error number, cleared by reading
ABORT_GRAPHICS = ESC + b".K"  # discard the HP-GL instructions still in the buffer
RESET_HANDSHAKE = ESC + b".R"

XON_THRESHOLD_MAX = 15_358  # [byte], the DXY-1000 series' largest ESC.I threshold


def _require_int(what: str, value: object) -> None:
    """An integer parameter must be one: %d would send 1.7 as 1 and True as 1."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise HpglRangeError(f"{what} {value!r} is not an integer")


@dataclass(frozen=True)
class PlotArea:
    """The carriage's travel in plotter units (inclusive): where PA may send the pen.

    The default is the HP 7470A's mechanical range on US letter paper (0…10300 × 0…7650, i.e.
    257.5 × 191.25 mm). Set the real plotter's range (the DXY-1300's A3 travel was not confirmed
    from a primary source; measure it with OA at the limits).
    """

    x_min: int = 0  # [plotter unit]
    y_min: int = 0  # [plotter unit]
    x_max: int = 10_300  # [plotter unit]
    y_max: int = 7_650  # [plotter unit]

    def __post_init__(self) -> None:
        for name in ("x_min", "y_min", "x_max", "y_max"):
            value = getattr(self, name)
            _require_int(f"PlotArea.{name}", value)
            if not HPGL_INT_MIN <= value <= HPGL_INT_MAX:
                raise HpglError(
                    f"PlotArea.{name} = {value} is outside the HP-GL integer range "
                    f"{HPGL_INT_MIN}…{HPGL_INT_MAX}"
                )
        if self.x_min >= self.x_max or self.y_min >= self.y_max:
            raise HpglError(
                f"PlotArea is empty: x {self.x_min}…{self.x_max}, y {self.y_min}…{self.y_max} "
                "(each min must be below its max)"
            )

    def contains(self, x: int, y: int) -> bool:
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max

    def clamp(self, x: float, y: float) -> tuple[float, float]:
        return (min(max(x, self.x_min), self.x_max), min(max(y, self.y_min), self.y_max))

    def describe(self, axis: str) -> str:
        lo, hi = (self.x_min, self.x_max) if axis == "x" else (self.y_min, self.y_max)
        return f"{lo}…{hi} plotter units ({lo * M_PER_UNIT:.5g}…{hi * M_PER_UNIT:.5g} m)"


HP7470A_LETTER = PlotArea(0, 0, 10_300, 7_650)
HP7470A_A4 = PlotArea(0, 0, 10_900, 7_650)


def metres_to_units(value_m: float, *, command: str, axis: str) -> int:
    """A coordinate [m] → the nearest plotter unit; a non-finite value names the command."""
    if not math.isfinite(value_m):
        raise HpglRangeError(f"{command}: {axis} = {value_m!r} m is not a finite number")
    return round(value_m * UNITS_PER_M)


def units_to_metres(units: float) -> float:
    """Plotter units → metres."""
    return units * M_PER_UNIT


def _check_in_area(
    command: str, target: tuple[int, int], target_m: tuple[float, float], area: PlotArea
) -> None:
    (x, y), (x_m, y_m) = target, target_m
    for axis, value, value_m, lo, hi in (
        ("x", x, x_m, area.x_min, area.x_max),
        ("y", y, y_m, area.y_min, area.y_max),
    ):
        if not lo <= value <= hi:
            raise HpglRangeError(
                f"{command}: {axis} = {value_m:.6g} m ({value} plotter units) is outside the "
                f"plot area {area.describe(axis)}"
            )


def encode_move(
    x_m: float, y_m: float, *, pen_down: bool, area: PlotArea
) -> tuple[bytes, int, int]:
    """A straight move to (x, y) [m] with the pen up or down: `PU;PAx,y;` or `PD;PAx,y;`.

    Returns the bytes and the target in plotter units. Out of `area` → `HpglRangeError`.
    """
    x = metres_to_units(x_m, command="PA", axis="x")
    y = metres_to_units(y_m, command="PA", axis="y")
    _check_in_area("PA", (x, y), (x_m, y_m), area)
    pen = PEN_DOWN if pen_down else PEN_UP
    return pen + b"PA%d,%d;" % (x, y), x, y


def encode_relative_move(
    dx_m: float, dy_m: float, *, pen_down: bool, start: tuple[int, int], area: PlotArea
) -> tuple[bytes, int, int]:
    """A move by (dx, dy) [m] from `start` [plotter units]: `PU;PRdx,dy;PA;` (PA restores absolute).

    The destination is range-checked like `encode_move`'s; returns it in plotter units.
    """
    dx = metres_to_units(dx_m, command="PR", axis="x")
    dy = metres_to_units(dy_m, command="PR", axis="y")
    x, y = start[0] + dx, start[1] + dy
    _check_in_area("PR", (x, y), (units_to_metres(x), units_to_metres(y)), area)
    pen = PEN_DOWN if pen_down else PEN_UP
    return pen + b"PR%d,%d;PA;" % (dx, dy), x, y


def encode_velocity(v_m_s: float) -> bytes:
    """VS: the pen-down speed [m/s] → `VSv;` in cm/s. Allowed: 0.0038…0.381 m/s (HP 7470A)."""
    if not math.isfinite(v_m_s) or not VS_STEP_M_S <= v_m_s <= VS_MAX_M_S:
        raise HpglRangeError(
            f"VS: velocity {v_m_s!r} m/s is outside {VS_STEP_M_S}…{VS_MAX_M_S} m/s "
            f"({VS_STEP_M_S * 100:.2f}…{VS_MAX_M_S * 100:.1f} cm/s)"
        )
    return b"VS%.2f;" % (v_m_s * 100.0)


def vs_speed(v_m_s: float) -> float:
    """The speed [m/s] a plotter runs for VS `v_m_s`: the nearest multiple of 0.38 cm/s, at least
    one step; 38.1 cm/s (the top speed, not itself a step) and above run at 38.1 (HP 7470A)."""
    if not (math.isfinite(v_m_s) and v_m_s >= 0.0):  # round(nan) raised ValueError
        raise HpglRangeError(f"VS: speed {v_m_s!r} m/s must be finite and ≥ 0")
    if v_m_s >= VS_MAX_M_S:
        return VS_MAX_M_S
    steps = max(1, round(v_m_s / VS_STEP_M_S))
    return min(steps * VS_STEP_M_S, VS_MAX_M_S)


def encode_select_pen(pen: int, *, pens: int = 8) -> bytes:
    """SP: select pen 1…`pens`, or 0 to put the pen away (DXY-1000 series: 8 pens)."""
    _require_int("SP: pen", pen)
    if not 0 <= pen <= pens:
        raise HpglRangeError(f"SP: pen {pen} is outside 0…{pens} (0 stores the pen)")
    return b"SP%d;" % pen


def encode_xon_xoff(threshold: int) -> bytes:
    """ESC.I / ESC.N: Xon/Xoff by DC1/DC3; the plotter sends Xoff below `threshold` free bytes."""
    _require_int("ESC.I: Xon/Xoff threshold", threshold)
    if not 1 <= threshold <= XON_THRESHOLD_MAX:
        raise HpglRangeError(
            f"ESC.I: Xon/Xoff threshold {threshold} bytes is outside 1…{XON_THRESHOLD_MAX}"
        )
    return ESC + b".I%d;;%d:" % (threshold, XON) + ESC + b".N;%d:" % XOFF


# --- responses -------------------------------------------------------------------------------


class RawPosition(NamedTuple):
    """OA's answer: the carriage's actual position and the pen's state."""

    x: int  # [plotter unit]
    y: int  # [plotter unit]
    pen_down: bool


class OutputStatus(enum.IntFlag):
    """OS: the status byte (HP 7470A bit meanings; power-up value 24 = INITIALIZED | READY)."""

    PEN_DOWN = 1
    P1_P2_CHANGED = 2
    DIGITIZED_POINT = 4
    INITIALIZED = 8  # set by power-up and IN; cleared when the status byte has been output
    READY = 16  # ready for data (pinch wheels down)
    ERROR = 32  # cleared when OE has output the error
    SERVICE_REQUEST = 64  # always 0 over RS-232
    UNUSED_7 = 128


class ExtendedStatus(enum.IntFlag):
    """ESC.O: the extended status word (HP 7470A; the DXY-1000 series uses 8 and 16 alike)."""

    BUFFER_EMPTY = 8  # buffer empty and ready for data
    PAUSED = 16  # HP: VIEW pressed; Roland: PAUSE lit — graphics suspended
    PAPER_LEVER_RAISED = 32  # HP 7470A only — graphics suspended


class HpglErrorCode(enum.IntEnum):
    """OE: the HP-GL error number (HP 7470A numbering; 4 and 7 are not used by the 7470A)."""

    NONE = 0
    INSTRUCTION_NOT_RECOGNIZED = 1
    WRONG_NUMBER_OF_PARAMETERS = 2
    BAD_PARAMETER = 3  # parameter out of range for the instruction
    ILLEGAL_CHARACTER = 4
    UNKNOWN_CHARACTER_SET = 5
    POSITION_OVERFLOW = 6
    BUFFER_OVERFLOW = 7
    PINCH_WHEELS_UP = 8  # a vector or PD received with the pinch wheels up


class IoErrorCode(enum.IntEnum):
    """ESC.E: the RS-232 (I/O) error number; reading it clears it."""

    NONE = 0
    OUTPUT_OVERLAP = 10  # an output request arrived while another was being answered
    INVALID_BYTE_AFTER_ESC = 11  # the byte after ESC . is no device-control instruction
    INVALID_BYTE_IN_PARAMETERS = 12
    PARAMETER_OUT_OF_RANGE = 13
    TOO_MANY_PARAMETERS = 14
    FRAMING_PARITY_OVERRUN = 15
    BUFFER_OVERFLOW = 16  # the input buffer overflowed: bytes were lost


_INT = re.compile(rb"[+-]?\d+")
_Code = TypeVar("_Code", bound=enum.IntEnum)


def _ints(raw: bytes, count: int, what: str, expected: str) -> list[int]:
    fields = raw.strip().split(b",")
    if len(fields) != count or not all(_INT.fullmatch(f.strip()) for f in fields):
        raise HpglResponseError(f"{what}: malformed response {raw!r} (expected {expected})")
    return [int(f) for f in fields]


def parse_actual_position(raw: bytes) -> RawPosition:
    """OA → (x, y, pen_down), e.g. b"1000,250,1"."""
    x, y, pen = _ints(raw, 3, "OA", "'x,y,pen': integers x and y, pen 0 or 1")
    if pen not in (0, 1):
        raise HpglResponseError(f"OA: malformed response {raw!r} (pen status {pen} is not 0 or 1)")
    if not (HPGL_INT_MIN <= x <= HPGL_INT_MAX and HPGL_INT_MIN <= y <= HPGL_INT_MAX):
        raise HpglResponseError(f"OA: malformed response {raw!r} (coordinate beyond ±32767)")
    return RawPosition(x, y, pen == 1)


def parse_output_status(raw: bytes) -> OutputStatus:
    """OS → the status flags, e.g. b"24" → INITIALIZED | READY."""
    (value,) = _ints(raw, 1, "OS", "one integer 0…255")
    if not 0 <= value <= 255:
        raise HpglResponseError(f"OS: malformed response {raw!r} (status byte outside 0…255)")
    return OutputStatus(value)


def _code(raw: bytes, what: str, kind: type[_Code]) -> _Code:
    (value,) = _ints(raw, 1, what, "one integer error number")
    try:
        return kind(value)
    except ValueError:
        valid = ", ".join(f"{c.value} ({c.name.lower()})" for c in kind)
        raise HpglResponseError(
            f"{what}: unknown error number {value} in {raw!r} (valid: {valid})"
        ) from None


def parse_output_error(raw: bytes) -> HpglErrorCode:
    """OE → the HP-GL error, e.g. b"1" → INSTRUCTION_NOT_RECOGNIZED."""
    return _code(raw, "OE", HpglErrorCode)


def parse_extended_error(raw: bytes) -> IoErrorCode:
    """ESC.E → the I/O error, e.g. b"16" → BUFFER_OVERFLOW."""
    return _code(raw, "ESC.E", IoErrorCode)


def parse_extended_status(raw: bytes) -> ExtendedStatus:
    """ESC.O → the extended status flags, e.g. b"8" → BUFFER_EMPTY."""
    (value,) = _ints(raw, 1, "ESC.O", "one integer status word")
    if not 0 <= value <= 0xFFFF or value & ~0x38:
        raise HpglResponseError(
            f"ESC.O: malformed response {raw!r} (only bits 8, 16 and 32 are defined)"
        )
    return ExtendedStatus(value)


def parse_buffer_space(raw: bytes) -> int:
    """ESC.B (or ESC.L) → a byte count, e.g. b"1024"."""
    (value,) = _ints(raw, 1, "ESC.B", "one non-negative integer byte count")
    if value < 0:
        raise HpglResponseError(f"ESC.B: malformed response {raw!r} (negative byte count)")
    return value


def parse_output_factors(raw: bytes) -> tuple[int, int]:
    """OF → plotter units per mm in x and y, e.g. b"40,40"."""
    x, y = _ints(raw, 2, "OF", "'x,y' units per mm")
    return x, y


def parse_identification(raw: bytes) -> str:
    """OI → the model string, e.g. b"7470A": printable ASCII, 1…32 characters."""
    text = raw.strip()
    if not 1 <= len(text) <= 32 or not all(0x20 <= b < 0x7F for b in text):
        raise HpglResponseError(
            f"OI: malformed response {raw!r} (expected 1…32 printable ASCII characters)"
        )
    return text.decode("ascii")
