"""The Fastrak protocol, pure: record parsing edge cases, units, commands, Euler angles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cellctl.errors import CellctlError
from cellctl.geometry import rotation_angle
from drivers.fastrak import (
    EulerAngles,
    FastrakConfigError,
    FastrakProtocolError,
    StatusFlags,
    Units,
    encode_output_list,
    euler_from_rotation,
    format_record,
    parse_record,
    parse_status_record,
    quaternion_from_rotation,
    rotation_from_euler,
)
from drivers.fastrak.driver import FastrakDriver
from drivers.fastrak.protocol import (
    RECORD_BYTES,
    RECORD_LENGTH,
    check_baud,
    decode_output_list,
    format_error_record,
    format_field,
    format_status_record,
    is_error_record,
    max_record_rate,
    transmission_time,
)

IN = 0.0254  # [m]
CM = 0.01  # [m]


def record(*fields: str, station: str = "1", status: str = " ") -> str:
    """A data line from its six 7-character fields."""
    assert all(len(f) == 7 for f in fields), fields
    return "0" + station + status + "".join(fields) + "\r\n"


CANONICAL = record("  12.34", " -56.78", "   0.00", " 123.45", " -45.00", "-179.99")


# --- Records ----------------------------------------------------------------------------------


def test_canonical_record_parses_to_si_in_inches_and_centimetres() -> None:
    r = parse_record(CANONICAL, units=Units.INCHES, stamp=12.5)
    assert r.station == 1
    assert r.status == " " and r.ok
    assert r.stamp == 12.5
    np.testing.assert_allclose(r.position_m, np.array([12.34, -56.78, 0.0]) * IN, atol=1e-12)
    np.testing.assert_allclose(r.euler_rad, np.radians([123.45, -45.0, -179.99]), atol=1e-12)
    r_cm = parse_record(CANONICAL.encode("ascii"), units=Units.CENTIMETERS, stamp=0.0)
    np.testing.assert_allclose(r_cm.position_m, np.array([12.34, -56.78, 0.0]) * CM, atol=1e-12)


def test_record_is_47_bytes_on_the_wire() -> None:
    assert len(CANONICAL) == RECORD_BYTES == 47
    assert len(format_record(1, [1, 2, 3], [4, 5, 6])) == 47


def test_position_is_read_only() -> None:
    r = parse_record(CANONICAL, units=Units.INCHES, stamp=0.0)
    with pytest.raises(ValueError):
        r.position_m[0] = 1.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("  12.34", 12.34),
        (" +12.34", 12.34),  # explicit plus
        ("+ 12.34", 12.34),  # sign byte in the first column
        ("-  5.67", -5.67),
        ("  -5.67", -5.67),
        ("-123.45", -123.45),  # full width, negative
        (" 999.99", 999.99),  # full width, positive (blank sign)
        ("+999.99", 999.99),
        ("  -0.00", 0.0),
        ("    .50", 0.5),  # no leading zero
        ("   0.01", 0.01),
    ],
)
def test_field_signs_and_widths(field: str, value: float) -> None:
    line = record(field, "   0.00", "   0.00", "   0.00", "   0.00", "   0.00")
    r = parse_record(line, units=Units.CENTIMETERS, stamp=0.0)
    assert r.position_m[0] == pytest.approx(value * CM, abs=1e-12)


def test_adjacent_full_width_fields_are_split_by_column() -> None:
    line = record("-123.45", "-100.00", "-999.99", "-179.99", " -89.99", "-180.00")
    r = parse_record(line, units=Units.INCHES, stamp=0.0)
    np.testing.assert_allclose(r.position_m, np.array([-123.45, -100.0, -999.99]) * IN)
    np.testing.assert_allclose(r.euler_rad, np.radians([-179.99, -89.99, -180.0]))


@pytest.mark.parametrize("status", [" ", "A", "z", "3", "*"])
def test_status_character_is_kept(status: str) -> None:
    line = record(*["   1.00"] * 6, status=status)
    r = parse_record(line, units=Units.INCHES, stamp=0.0)
    assert r.status == status
    assert r.ok is (status == " ")


@pytest.mark.parametrize("station", ["1", "2", "3", "4"])
def test_stations(station: str) -> None:
    line = record(*["   1.00"] * 6, station=station)
    assert parse_record(line, units=Units.INCHES, stamp=0.0).station == int(station)


@pytest.mark.parametrize(
    ("line", "field", "words"),
    [
        ("", "record type", "empty line"),
        ("\r\n", "record type", "empty line"),
        ("2" + CANONICAL[1:], "record type", "'2'"),
        ("X" + CANONICAL[1:], "record type", "'X'"),
        (CANONICAL[:20] + "\r\n", "length", "20 characters, expected 45"),
        (CANONICAL[:-2] + "  1.00\r\n", "length", "51 characters"),
        ("00" + CANONICAL[2:], "station", "'0'"),
        ("05" + CANONICAL[2:], "station", "'5'"),
        ("0A" + CANONICAL[2:], "station", "'A'"),
        ("01\x07" + CANONICAL[3:], "status", "printable"),
        ("01\t" + CANONICAL[3:], "status", "printable"),
    ],
)
def test_malformed_header_and_length(line: str, field: str, words: str) -> None:
    with pytest.raises(FastrakProtocolError) as info:
        parse_record(line, units=Units.INCHES, stamp=0.0)
    assert info.value.field == field
    assert words in str(info.value)
    assert isinstance(info.value, CellctlError)


@pytest.mark.parametrize(
    "bad",
    [
        "  12.3 ",  # one decimal, trailing blank
        "  1.234",  # three decimals
        "  12,34",  # comma
        "       ",  # blank
        " 1.0e+1",  # exponent
        "--12.34",  # two signs
        " 12.34-",  # sign behind
        "1234.56",  # no room for the sign
        "  12.3Z",  # a letter
        " 12. 34",  # blank inside
    ],
)
def test_malformed_field_names_field_and_columns(bad: str) -> None:
    line = record("   1.00", bad, "   1.00", "   1.00", "   1.00", "   1.00")
    with pytest.raises(FastrakProtocolError) as info:
        parse_record(line, units=Units.INCHES, stamp=0.0)
    assert info.value.field == "y"
    assert info.value.line == line.rstrip("\r\n")
    message = str(info.value)
    assert "columns 11–17" in message and repr(bad) in message and repr(info.value.line) in message


@pytest.mark.parametrize(
    ("index", "name", "value"),
    [(3, "azimuth", " 180.01"), (4, "elevation", "  90.01"), (4, "elevation", " -95.00")],
)
def test_angles_out_of_range(index: int, name: str, value: str) -> None:
    fields = ["   1.00"] * 6
    fields[index] = value
    with pytest.raises(FastrakProtocolError) as info:
        parse_record(record(*fields), units=Units.INCHES, stamp=0.0)
    assert info.value.field == name
    assert "outside" in str(info.value)


def test_non_ascii_byte_is_reported_with_its_column() -> None:
    line = CANONICAL.encode("ascii")
    line = line[:10] + b"\xb5" + line[11:]
    with pytest.raises(FastrakProtocolError) as info:
        parse_record(line, units=Units.INCHES, stamp=0.0)
    assert info.value.field == "encoding"
    assert "0xb5 at column 11" in str(info.value)


@pytest.mark.parametrize("digits", ["١٢.٣٤", "１２.３４"])  # Arabic-Indic, full-width
def test_a_text_line_with_non_ascii_digits_is_refused_with_its_column(digits: str) -> None:
    """A line given as text: before, the fields' \\d took any Unicode digit (12.34)."""
    line = CANONICAL[:3] + digits.rjust(7) + CANONICAL[10:]
    with pytest.raises(FastrakProtocolError) as info:
        parse_record(line, units=Units.INCHES, stamp=0.0)
    assert info.value.field == "encoding" and "is not ASCII" in str(info.value)


def test_non_finite_stamp_is_refused() -> None:
    with pytest.raises(CellctlError, match="stamp"):
        parse_record(CANONICAL, units=Units.INCHES, stamp=math.nan)


@given(
    position=st.lists(st.floats(-999.99, 999.99), min_size=3, max_size=3),
    azimuth=st.floats(-180.0, 180.0),
    elevation=st.floats(-90.0, 90.0),
    roll=st.floats(-180.0, 180.0),
    units=st.sampled_from(list(Units)),
)
def test_format_parse_round_trip_to_the_resolution(
    position: list[float], azimuth: float, elevation: float, roll: float, units: Units
) -> None:
    euler = [azimuth, elevation, roll]
    line = format_record(1, position, euler)
    assert len(line) == RECORD_BYTES
    r = parse_record(line, units=units, stamp=0.0)
    np.testing.assert_allclose(r.position_m / units.metres, position, atol=0.005 + 1e-9)
    np.testing.assert_allclose(np.degrees(r.euler_rad), euler, atol=0.005 + 1e-9)


def test_format_field_refuses_what_does_not_fit() -> None:
    assert format_field(-0.004) == "  -0.00"
    assert format_field(999.994) == " 999.99"
    for value in (1000.0, -999.996, math.inf, math.nan):
        with pytest.raises(CellctlError, match="does not fit"):
            format_field(value)


# --- Orientation --------------------------------------------------------------------------------

angles = st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi))


@given(angles)
def test_rotation_is_the_manuals_attitude_matrix(a: tuple[float, float, float]) -> None:
    """Appendix C: columns are the receiver's x, y, z axes in the source frame."""
    az, el, rl = a
    ca, sa, ce, se, cr, sr = (f(x) for x in (az, el, rl) for f in (math.cos, math.sin))
    x_axis = [ca * ce, sa * ce, -se]
    y_axis = [ca * se * sr - sa * cr, ca * cr + sa * se * sr, ce * sr]
    z_axis = [ca * se * cr + sa * sr, sa * se * cr - ca * sr, ce * cr]
    expected = np.column_stack([x_axis, y_axis, z_axis])
    np.testing.assert_allclose(rotation_from_euler(a), expected, atol=1e-12)


@given(angles)
def test_euler_round_trip(a: tuple[float, float, float]) -> None:
    R = rotation_from_euler(a)
    back = euler_from_rotation(R)
    assert isinstance(back, EulerAngles)
    assert rotation_angle(rotation_from_euler(back).T @ R) < 1e-9
    assert back.elevation == pytest.approx(a[1], abs=1e-9)


def test_euler_at_gimbal_lock_keeps_the_rotation() -> None:
    R = rotation_from_euler((0.3, math.pi / 2, 0.2))
    back = euler_from_rotation(R)
    assert back.roll == 0.0
    assert back.elevation == pytest.approx(math.pi / 2)
    assert rotation_angle(rotation_from_euler(back).T @ R) < 1e-7


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@given(angles)
def test_quaternion_is_xyzw_and_matches_the_matrix(a: tuple[float, float, float]) -> None:
    R = rotation_from_euler(a)
    q = quaternion_from_rotation(R)
    assert q.shape == (4,)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert q[3] >= 0.0
    np.testing.assert_allclose(quaternion_to_matrix(q), R, atol=1e-9)


def test_quaternion_of_a_half_turn_about_z() -> None:
    R = rotation_from_euler((math.pi, 0.0, 0.0))
    np.testing.assert_allclose(np.abs(quaternion_from_rotation(R)), [0, 0, 1, 0], atol=1e-12)


def test_record_pose() -> None:
    line = record("  10.00", " -20.00", "   5.00", "  90.00", "   0.00", "   0.00")
    r = parse_record(line, units=Units.CENTIMETERS, stamp=0.0)
    X = r.X_SR()
    assert X.shape == (4, 4)
    np.testing.assert_allclose(X[:3, 3], [0.10, -0.20, 0.05])
    # Azimuth 90°: the receiver's x axis points along the source's y axis.
    np.testing.assert_allclose(X[:3, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(X[3], [0, 0, 0, 1])
    np.testing.assert_allclose(r.quaternion_SR(), [0, 0, math.sqrt(0.5), math.sqrt(0.5)])


# --- Commands, status and error records ---------------------------------------------------------


def test_commands() -> None:
    assert Units.INCHES.command == b"U"
    assert Units.CENTIMETERS.command == b"u"
    assert encode_output_list(1) == b"O1,2,4,1\r"
    assert encode_output_list(3, [2, 1]) == b"O3,2,1\r"
    assert decode_output_list("O1,2,4,1") == (1, (2, 4, 1))
    with pytest.raises(FastrakConfigError, match="1–4"):
        encode_output_list(5)


def test_units_parse_lists_choices() -> None:
    assert Units.parse("cm") is Units.CENTIMETERS
    assert Units.parse(Units.INCHES) is Units.INCHES
    with pytest.raises(FastrakConfigError, match="'in', 'cm'"):
        Units.parse("mm")


def test_baud_rates_and_wire_time() -> None:
    assert check_baud(115200) == 115200
    with pytest.raises(FastrakConfigError, match="9600"):
        check_baud(12345)
    # The manual: 47 bytes take 4 ms at 115.2 kbaud (10 bits a byte).
    assert transmission_time(115200) == pytest.approx(4.08e-3, abs=1e-5)
    assert max_record_rate(115200) == 120.0
    assert max_record_rate(9600) == pytest.approx(9600 / 470)


@pytest.mark.parametrize(
    ("code", "units", "ascii", "continuous"),
    [
        ("3F0", Units.INCHES, True, False),
        ("3F2", Units.CENTIMETERS, True, False),
        ("3F1", Units.INCHES, False, False),
        ("3FE", Units.CENTIMETERS, True, True),
        ("3F9", Units.INCHES, False, True),
    ],
)
def test_status_record_flags_as_the_manual_tabulates(
    code: str, units: Units, ascii: bool, continuous: bool
) -> None:
    s = parse_status_record(f"21S{code}    F31    4.00 some system id\r\n")
    assert (s.station, s.units, s.ascii, s.continuous) == (1, units, ascii, continuous)
    assert s.bit_error == "   "


def test_status_record_round_trip_and_errors() -> None:
    flags = StatusFlags.CENTIMETERS | StatusFlags.CONTINUOUS
    s = parse_status_record(format_status_record(2, flags))
    assert s.station == 2 and s.units is Units.CENTIMETERS and s.continuous and s.ascii
    with pytest.raises(FastrakProtocolError) as info:
        parse_status_record("21SXYZ   ")
    assert info.value.field == "flags"
    with pytest.raises(FastrakProtocolError):
        parse_status_record(CANONICAL)
    # int(…, 16) took these; "-3F" became BINARY | 960, reported as "not ASCII".
    for flags_text in (" 3F", "0x3", "3_F", "-3F", "+3F"):
        with pytest.raises(FastrakProtocolError, match="not hexadecimal") as info:
            parse_status_record(f"21S{flags_text}   ")
        assert info.value.field == "flags"


def test_error_records() -> None:
    line = format_error_record("Z", -99).decode().rstrip("\r\n")
    assert is_error_record(line)
    assert not is_error_record(CANONICAL)
    assert not is_error_record("21S3F0")


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"units": "mm"}, "'in', 'cm'"),
        ({"baud": 14400}, "115200"),
        ({"station": 0}, "1–4"),
        ({"latency": -1.0}, "latency"),
        ({"queue_size": 0}, "queue_size"),
    ],
)
def test_driver_arguments_are_checked_at_construction(
    kwargs: dict[str, object], words: str
) -> None:
    with pytest.raises(FastrakConfigError, match=words):
        FastrakDriver("/dev/null", **kwargs)  # type: ignore[arg-type]


def test_record_length_constant() -> None:
    assert RECORD_LENGTH == 45
