"""The Fastrak serial protocol, pure: commands to bytes, ASCII lines to typed records.

Everything here is a function of its arguments (no I/O, no clock). Units are converted at this
edge: a record's position comes out in metres and its angles in radians, whatever the device
was set to. See README.md for the subset implemented and where each fact comes from.

A data record, with the output list ``O<station>,2,4,1`` (the factory default list), is 47
bytes on the wire: 3 header bytes, six 7-byte fields, CR LF::

    0 1 _ Sxxx.xx Sxxx.xx Sxxx.xx Sxxx.xx Sxxx.xx Sxxx.xx CR LF
    | | |  x       y       z       az      el      roll
    | | status (system error code; a space when there is none)
    | station number (1–4)
    record type "0"

where S is the sign byte ("-", "+" or a space) and the numbers carry two decimals: positions
in inches or centimetres (the 'U' / 'u' selection), angles in degrees.
"""

from __future__ import annotations

import enum
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from cellctl.geometry import Array, transform

from .errors import FastrakConfigError, FastrakError, FastrakProtocolError
from .orientation import EulerAngles, quaternion_from_rotation, rotation_from_euler

# --- The device's constants -------------------------------------------------------------------

UPDATE_RATE_HZ = 120.0  # [Hz] with one receiver (the rate is shared among active receivers)
LATENCY_S = 3.75e-3  # [s] effective latency: mid-sample to record in the output buffer
BAUD_RATES = (2400, 4800, 9600, 19200, 38400, 57600, 115200)  # the 'o' command's choices
BITS_PER_BYTE = 10  # on the wire: start bit, 8 data bits, stop bit (no parity at 8 bits)
STATIONS = (1, 2, 3, 4)  # a station is a transmitter–receiver pair, one per receiver socket


class Units(enum.Enum):
    """The length unit the device reports positions in ('U' inches, 'u' centimetres)."""

    INCHES = "in"
    CENTIMETERS = "cm"

    @property
    def metres(self) -> float:
        """Metres per unit [m]."""
        return 0.0254 if self is Units.INCHES else 0.01

    @property
    def command(self) -> bytes:
        """The one-byte command that selects this unit."""
        return b"U" if self is Units.INCHES else b"u"

    @classmethod
    def parse(cls, value: Units | str) -> Units:
        """A `Units` from itself or its name in a cell file ("in" or "cm")."""
        if isinstance(value, Units):
            return value
        for units in cls:
            if value == units.value:
                return units
        choices = ", ".join(repr(u.value) for u in cls)
        raise FastrakConfigError(f"Fastrak units {value!r} unknown; choose one of {choices}")


class OutputItem(enum.IntEnum):
    """Items of the 'O' output list that this driver uses (original precision)."""

    SPACE = 0  # one ASCII space
    CRLF = 1  # carriage return, line feed
    POSITION = 2  # x, y, z: 3 fields Sxxx.xx [in] or [cm]
    EULER = 4  # azimuth, elevation, roll: 3 fields Sxxx.xx [deg]


RECORD_ITEMS = (OutputItem.POSITION, OutputItem.EULER, OutputItem.CRLF)

# --- Commands ---------------------------------------------------------------------------------

CONTINUOUS_ON = b"C"  # stream records from every active station
CONTINUOUS_OFF = b"c"  # stop streaming
SINGLE_RECORD = b"P"  # one record from every active station
ASCII_FORMAT = b"F"
BINARY_FORMAT = b"f"
STATUS = b"S"  # ask for the system status record
COMMAND_END = b"\r"  # ends a command that takes parameters ("<>" in the manual)


def encode_output_list(station: int, items: Sequence[int] = RECORD_ITEMS) -> bytes:
    """The 'O' command that sets `station`'s output list, e.g. b"O1,2,4,1\\r"."""
    check_station(station)
    if not items:
        raise FastrakConfigError("an output list needs at least one item")
    return b"O" + ",".join(str(int(i)) for i in (station, *items)).encode("ascii") + COMMAND_END


def decode_output_list(command: str) -> tuple[int, tuple[int, ...]]:
    """Station and items of an 'O' command's text (without its CR), e.g. "O1,2,4,1"."""
    if not command.startswith("O"):
        raise FastrakError(f"not an output-list command: {command!r}")
    parts = command[1:].split(",")
    try:
        numbers = [int(p) for p in parts]
    except ValueError:
        raise FastrakError(f"output-list command {command!r} has a non-numeric field") from None
    check_station(numbers[0])
    return numbers[0], tuple(numbers[1:])


def check_station(station: int) -> int:
    """`station` if it is one of 1–4, else a FastrakConfigError."""
    if station not in STATIONS:
        raise FastrakConfigError(f"Fastrak station {station!r} invalid; choose one of 1–4")
    return station


def check_baud(baud: int) -> int:
    """`baud` if the Fastrak offers it, else a FastrakConfigError listing those it does."""
    if baud not in BAUD_RATES:
        choices = ", ".join(str(b) for b in BAUD_RATES)
        raise FastrakConfigError(f"Fastrak baud rate {baud!r} invalid; choose one of {choices}")
    return baud


# --- The data record --------------------------------------------------------------------------

HEADER_WIDTH = 3  # record type, station, status
FIELD_WIDTH = 7  # Sxxx.xx
FIELD_NAMES = ("x", "y", "z", "azimuth", "elevation", "roll")
RECORD_LENGTH = HEADER_WIDTH + FIELD_WIDTH * len(FIELD_NAMES)  # 45 characters, CR LF excluded
RECORD_BYTES = RECORD_LENGTH + 2  # 47 bytes on the wire
DATA_RECORD = "0"
SYSTEM_RECORD = "2"

_FIELD = re.compile(r" *[+-]? *\d{0,3}\.\d{2}", re.ASCII)  # ASCII: \d is no Arabic digit
_HEX3 = re.compile(r"[0-9A-Fa-f]{3}")  # int(…, 16) would take " 3F", "0x3", "-3F", "3_F"
_ANGLE_LIMITS = {"azimuth": 180.0, "elevation": 90.0, "roll": 180.0}  # [deg] |angle| ≤ limit


def transmission_time(baud: int, nbytes: int = RECORD_BYTES) -> float:
    """Time [s] that `nbytes` take on the wire at `baud`."""
    return nbytes * BITS_PER_BYTE / baud


def max_record_rate(baud: int, nbytes: int = RECORD_BYTES) -> float:
    """Records per second [Hz] the port can carry: the lower of the device rate and the wire."""
    return min(UPDATE_RATE_HZ, 1.0 / transmission_time(baud, nbytes))


@dataclass(frozen=True, eq=False)
class FastrakRecord:
    """One sample of receiver R's pose in the source frame S, in SI units.

    `position_m` is read-only. `stamp` is when the field was sampled, on the clock the driver
    was given (the cell's monotonic clock): arrival time less the device latency and the
    record's transmission time.
    """

    station: int  # 1–4
    position_m: Array  # (3,) [m] p_SR: R's origin in S
    euler_rad: EulerAngles  # [rad] azimuth, elevation, roll of R in S
    stamp: float  # [s] when sampled
    status: str = " "  # the device's system error code; " " when there is none

    @property
    def ok(self) -> bool:
        """Whether the device flagged no error in this record."""
        return self.status == " "

    def R_SR(self) -> Array:
        """R's orientation in S (3, 3)."""
        return rotation_from_euler(self.euler_rad)

    def X_SR(self) -> Array:
        """R's pose in S (4, 4), metres."""
        return transform(self.R_SR(), self.position_m)

    def quaternion_SR(self) -> Array:
        """R's orientation in S as a unit quaternion (4,), x, y, z, w."""
        return quaternion_from_rotation(self.R_SR())


def format_field(value: float) -> str:
    """`value` as a 7-character Sxxx.xx field (two decimals, sign or blank in front)."""
    text = f"{value:7.2f}"
    if len(text) != FIELD_WIDTH or not _FIELD.fullmatch(text):
        raise FastrakError(f"{value!r} does not fit a Fastrak Sxxx.xx field (|value| < 999.995)")
    return text


def format_data_record(
    station: int,
    items: Sequence[int],
    position: ArrayLike,
    euler_deg: ArrayLike,
    *,
    status: str = " ",
) -> bytes:
    """The ASCII data record of any output list of items 0 (space), 1 (CR LF), 2 (position)
    and 4 (Euler angles), as the device writes it.

    `position` (3,) is in the device's current units [in] or [cm]; `euler_deg` (3,) is
    azimuth, elevation, roll [deg].
    """
    check_station(station)
    if len(status) != 1 or not status.isprintable() or not status.isascii():
        raise FastrakError(f"status must be one printable ASCII character, got {status!r}")
    position = np.asarray(position, dtype=float).reshape(3)
    euler_deg = np.asarray(euler_deg, dtype=float).reshape(3)
    parts = [f"{DATA_RECORD}{station}{status}"]
    for item in items:
        if item == OutputItem.SPACE:
            parts.append(" ")
        elif item == OutputItem.CRLF:
            parts.append("\r\n")
        elif item == OutputItem.POSITION:
            parts.extend(format_field(float(v)) for v in position)
        elif item == OutputItem.EULER:
            parts.extend(format_field(float(v)) for v in euler_deg)
        else:
            valid = ", ".join(f"{int(i)} ({i.name.lower()})" for i in OutputItem)
            raise FastrakError(f"output item {item!r} not implemented; valid: {valid}")
    return "".join(parts).encode("ascii")


def format_record(
    station: int, position: ArrayLike, euler_deg: ArrayLike, *, status: str = " "
) -> bytes:
    """The ASCII data record of output list 2,4,1 with its CR LF (47 bytes); units as in
    `format_data_record`."""
    return format_data_record(station, RECORD_ITEMS, position, euler_deg, status=status)


def strip_line(line: bytes | str) -> str:
    """The text of a line with its CR LF (or LF) removed; bytes that are not ASCII raise."""
    if isinstance(line, bytes):
        raw = line.rstrip(b"\r\n")
        try:
            return raw.decode("ascii")
        except UnicodeDecodeError as e:
            shown = raw.decode("latin-1")  # shown as is; the message names the byte
            raise FastrakProtocolError(
                shown, "encoding", f"byte 0x{raw[e.start]:02x} at column {e.start + 1} is not ASCII"
            ) from None
    text = line.rstrip("\r\n")
    column = next((i for i, c in enumerate(text) if not c.isascii()), None)
    if column is not None:
        raise FastrakProtocolError(
            text, "encoding", f"{text[column]!r} at column {column + 1} is not ASCII"
        )
    return text


def parse_field(line: str, index: int) -> float:
    """Field `index` (0–5) of a data record's text, in the device's units or degrees."""
    name = FIELD_NAMES[index]
    start = HEADER_WIDTH + FIELD_WIDTH * index
    text = line[start : start + FIELD_WIDTH]
    where = f"columns {start + 1}–{start + FIELD_WIDTH}"
    if not _FIELD.fullmatch(text):
        raise FastrakProtocolError(line, name, f"{where} {text!r} is not a Sxxx.xx number")
    value = float(text.replace(" ", ""))
    limit = _ANGLE_LIMITS.get(name)
    if limit is not None and abs(value) > limit:
        raise FastrakProtocolError(line, name, f"{where} {value}° is outside ±{limit:g}°")
    return value


def parse_record(line: bytes | str, *, units: Units, stamp: float) -> FastrakRecord:
    """The record in one ASCII data line (output list 2,4,1), converted to SI.

    `units` is the unit the device was set to; `stamp` [s] when the record was sampled. Any
    deviation from the layout raises FastrakProtocolError naming the line and the field.
    """
    text = strip_line(line)
    if not text or text[0] != DATA_RECORD:
        found = repr(text[0]) if text else "an empty line"
        raise FastrakProtocolError(text, "record type", f"expected '0', found {found}")
    if len(text) != RECORD_LENGTH:
        raise FastrakProtocolError(
            text,
            "length",
            f"{len(text)} characters, expected {RECORD_LENGTH} "
            f"({HEADER_WIDTH} header + {len(FIELD_NAMES)} fields of {FIELD_WIDTH})",
        )
    if text[1] not in "1234":
        raise FastrakProtocolError(text, "station", f"{text[1]!r} is not one of 1–4")
    status = text[2]
    if not (status.isascii() and status.isprintable()):
        raise FastrakProtocolError(text, "status", f"{status!r} is not a printable character")
    if not math.isfinite(stamp):
        raise FastrakError(f"stamp must be finite, got {stamp!r}")
    values = [parse_field(text, i) for i in range(len(FIELD_NAMES))]
    position_m = np.array(values[:3]) * units.metres
    position_m.flags.writeable = False
    azimuth, elevation, roll = (math.radians(v) for v in values[3:])
    return FastrakRecord(
        station=int(text[1]),
        position_m=position_m,
        euler_rad=EulerAngles(azimuth, elevation, roll),
        stamp=stamp,
        status=status,
    )


# --- System records ('2'): the status record and command errors --------------------------------


class StatusFlags(enum.IntFlag):
    """The status record's configuration bits (bytes 4–6, hexadecimal)."""

    BINARY = 0x1  # clear: ASCII output
    CENTIMETERS = 0x2  # clear: inches
    COMPENSATION = 0x4
    CONTINUOUS = 0x8
    TRACKER = 0x10  # always set ("Configuration: 1 = Tracker")
    RESERVED = 0x3E0  # always set on the devices the manual describes (codes 3F0–3FF)


class FastrakStatus(NamedTuple):
    """The parts of the 'S' status record this driver checks."""

    station: int
    flags: StatusFlags
    bit_error: str  # the 3-character BIT error code; blank when there is none

    @property
    def units(self) -> Units:
        return Units.CENTIMETERS if StatusFlags.CENTIMETERS in self.flags else Units.INCHES

    @property
    def ascii(self) -> bool:
        return StatusFlags.BINARY not in self.flags

    @property
    def continuous(self) -> bool:
        return StatusFlags.CONTINUOUS in self.flags


def format_status_record(
    station: int, flags: StatusFlags, *, bit_error: str = "   ", version: str = "  4.00"
) -> bytes:
    """A status record: "2", station, "S", 3 hex flags, 3-character BIT code, then the ID tag,
    sensor map, firmware version and system identification (filled in plausibly)."""
    check_station(station)
    flags |= StatusFlags.TRACKER | StatusFlags.RESERVED
    ident = "cellctl FastrakEmulator".ljust(32)
    text = f"{SYSTEM_RECORD}{station}S{int(flags):03X}{bit_error:3.3} F3{station}  {version}{ident}"
    return text.encode("ascii") + b"\r\n"


def parse_status_record(line: bytes | str) -> FastrakStatus:
    """The station, configuration flags and BIT error code of an 'S' status record."""
    text = strip_line(line)
    if len(text) < 9 or text[0] != SYSTEM_RECORD or text[2] != "S":
        raise FastrakProtocolError(text, "record type", "not a status record ('2', station, 'S')")
    if text[1] not in "1234":
        raise FastrakProtocolError(text, "station", f"{text[1]!r} is not one of 1–4")
    if not _HEX3.fullmatch(text[3:6]):
        raise FastrakProtocolError(text, "flags", f"columns 4–6 {text[3:6]!r} are not hexadecimal")
    flags = StatusFlags(int(text[3:6], 16))
    return FastrakStatus(station=int(text[1]), flags=flags, bit_error=text[6:9])


def is_error_record(line: str) -> bool:
    """Whether a line is the device's answer to a command it rejected ("2", blank, "E")."""
    return len(line) >= 3 and line[0] == SYSTEM_RECORD and line[2] == "E"


def format_error_record(command: str, code: int) -> bytes:
    """The device's error record for a rejected `command` (code −99: undefined input)."""
    return f"{SYSTEM_RECORD} E*ERROR*{command}*ERROR* EC{code}\r\n".encode("ascii", "replace")
