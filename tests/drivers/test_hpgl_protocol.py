"""HP-GL encoding and decoding, and the emulated carriage's speed profile: pure, no port."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cellctl.errors import CellctlError
from drivers.roland_hpgl import protocol as p
from drivers.roland_hpgl.errors import HpglError, HpglRangeError, HpglResponseError
from drivers.roland_hpgl.motion import TrapezoidProfile

AREA = p.HP7470A_LETTER  # 0…10300 × 0…7650 plotter units


# --- units and encoding ------------------------------------------------------------------------


def test_a_plotter_unit_is_a_fortieth_of_a_millimetre() -> None:
    assert p.UNITS_PER_MM == 40
    assert p.metres_to_units(0.001, command="PA", axis="x") == 40
    assert p.units_to_metres(40) == pytest.approx(0.001)
    assert p.metres_to_units(0.1, command="PA", axis="x") == 4000


def test_errors_sit_under_the_package_base() -> None:
    assert issubclass(HpglError, CellctlError)
    for kind in (HpglRangeError, HpglResponseError):
        assert issubclass(kind, HpglError)


@pytest.mark.parametrize(
    ("pen_down", "expected"), [(False, b"PU;PA4000,2000;"), (True, b"PD;PA4000,2000;")]
)
def test_encode_move(pen_down: bool, expected: bytes) -> None:
    data, x, y = p.encode_move(0.1, 0.05, pen_down=pen_down, area=AREA)
    assert (data, x, y) == (expected, 4000, 2000)


def test_encode_move_accepts_the_area_corners() -> None:
    for x_m, y_m in [(0.0, 0.0), (0.2575, 0.19125)]:
        p.encode_move(x_m, y_m, pen_down=False, area=AREA)


@pytest.mark.parametrize(
    ("x_m", "y_m", "axis", "limit"),
    [
        (-0.000025, 0.0, "x", "0…10300"),
        (0.2576, 0.0, "x", "0…10300"),
        (0.0, 0.2, "y", "0…7650"),
        (0.0, -1.0, "y", "0…7650"),
    ],
)
def test_encode_move_out_of_area_names_command_axis_and_limit(
    x_m: float, y_m: float, axis: str, limit: str
) -> None:
    with pytest.raises(HpglRangeError) as info:
        p.encode_move(x_m, y_m, pen_down=False, area=AREA)
    message = str(info.value)
    assert message.startswith("PA:")
    assert f"{axis} = " in message
    assert limit in message
    assert "plot area" in message


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_encode_move_refuses_non_finite(bad: float) -> None:
    with pytest.raises(HpglRangeError, match=r"PA: x = .* not a finite number"):
        p.encode_move(bad, 0.0, pen_down=False, area=AREA)


def test_encode_relative_move_checks_the_destination() -> None:
    data, x, y = p.encode_relative_move(0.001, -0.0005, pen_down=True, start=(100, 100), area=AREA)
    assert (data, x, y) == (b"PD;PR40,-20;PA;", 140, 80)
    with pytest.raises(HpglRangeError, match=r"PR: y = .*outside the plot area"):
        p.encode_relative_move(0.0, -0.003, pen_down=False, start=(100, 100), area=AREA)


@given(
    x=st.integers(AREA.x_min, AREA.x_max),
    y=st.integers(AREA.y_min, AREA.y_max),
    pen=st.booleans(),
)
def test_units_survive_the_metre_round_trip(x: int, y: int, pen: bool) -> None:
    data, xe, ye = p.encode_move(
        p.units_to_metres(x), p.units_to_metres(y), pen_down=pen, area=AREA
    )
    assert (xe, ye) == (x, y)
    assert data.endswith(b"PA%d,%d;" % (x, y))


def test_encode_velocity_in_centimetres_per_second() -> None:
    assert p.encode_velocity(0.381) == b"VS38.10;"
    assert p.encode_velocity(0.02) == b"VS2.00;"


@pytest.mark.parametrize("bad", [0.0, 0.001, 0.5, -0.1, math.nan])
def test_encode_velocity_out_of_range(bad: float) -> None:
    with pytest.raises(HpglRangeError, match=r"VS: velocity .* outside 0\.0038…0\.381 m/s"):
        p.encode_velocity(bad)


def test_vs_runs_in_steps_of_0_38_cm_per_s() -> None:
    assert p.vs_speed(0.04) == pytest.approx(0.0418)  # 11 steps
    assert p.vs_speed(0.0001) == pytest.approx(0.0038)  # at least one step
    assert p.vs_speed(0.381) == pytest.approx(0.381)  # the ceiling


def test_select_pen_range() -> None:
    assert p.encode_select_pen(0) == b"SP0;"
    assert p.encode_select_pen(8) == b"SP8;"
    with pytest.raises(HpglRangeError, match=r"SP: pen 9 is outside 0…8"):
        p.encode_select_pen(9)
    for not_a_pen in (1.7, True):  # %d sent both as pen 1
        with pytest.raises(HpglRangeError, match=r"SP: pen .* is not an integer"):
            p.encode_select_pen(not_a_pen)  # type: ignore[arg-type]


def test_integer_parameters_take_no_float_and_speeds_no_nan() -> None:
    with pytest.raises(HpglRangeError, match=r"threshold 1\.5 is not an integer"):
        p.encode_xon_xoff(1.5)  # type: ignore[arg-type]
    with pytest.raises(HpglRangeError, match=r"PlotArea\.x_max 100\.7 is not an integer"):
        p.PlotArea(0, 0, 100.7, 100)  # type: ignore[arg-type]
    with pytest.raises(HpglRangeError, match="VS: speed nan"):
        p.vs_speed(math.nan)
    assert p.vs_speed(0.0) == pytest.approx(p.VS_STEP_M_S)  # at least one step, as before


def test_xon_xoff_setup_sequence() -> None:
    assert p.encode_xon_xoff(80) == b"\x1b.I80;;17:\x1b.N;19:"
    with pytest.raises(HpglRangeError, match=r"^ESC\.I"):
        p.encode_xon_xoff(0)


def test_plot_area_validates_itself() -> None:
    with pytest.raises(HpglError, match="PlotArea is empty"):
        p.PlotArea(0, 0, 0, 100)
    with pytest.raises(HpglError, match=r"PlotArea.x_max = 40000 .* -32768…32767"):
        p.PlotArea(0, 0, 40_000, 100)


# --- responses ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("raw", "expected"),
    [
        (b"0,0,0", p.RawPosition(0, 0, False)),
        (b"10300,7650,1", p.RawPosition(10300, 7650, True)),
        (b" 12, -3 ,0 ", p.RawPosition(12, -3, False)),
        (b"+5,6,1", p.RawPosition(5, 6, True)),
    ],
)
def test_parse_actual_position(raw: bytes, expected: p.RawPosition) -> None:
    assert p.parse_actual_position(raw) == expected


@pytest.mark.parametrize(
    "raw",
    [b"", b"1,2", b"1,2,3", b"1,2,0,4", b"a,b,c", b"1.5,2,0", b"#\xfe?!~", b"1,2,-1", b"99999,0,0"],
)
def test_parse_actual_position_malformed_names_the_bytes(raw: bytes) -> None:
    with pytest.raises(HpglResponseError) as info:
        p.parse_actual_position(raw)
    assert str(info.value).startswith("OA: malformed response")
    assert repr(raw) in str(info.value)


def test_parse_output_status_decodes_bits() -> None:
    status = p.parse_output_status(b"24")
    assert status == p.OutputStatus.INITIALIZED | p.OutputStatus.READY
    assert p.OutputStatus.PEN_DOWN not in status
    assert p.parse_output_status(b"49") == (
        p.OutputStatus.PEN_DOWN | p.OutputStatus.READY | p.OutputStatus.ERROR
    )


@pytest.mark.parametrize("raw", [b"256", b"-1", b"x", b"1,2", b""])
def test_parse_output_status_malformed(raw: bytes) -> None:
    with pytest.raises(HpglResponseError, match=r"^OS: "):
        p.parse_output_status(raw)


def test_parse_output_error_names_the_error() -> None:
    assert p.parse_output_error(b"0") is p.HpglErrorCode.NONE
    assert p.parse_output_error(b"1") is p.HpglErrorCode.INSTRUCTION_NOT_RECOGNIZED
    assert p.parse_output_error(b"3") is p.HpglErrorCode.BAD_PARAMETER
    with pytest.raises(HpglResponseError, match=r"OE: unknown error number 9 in b'9' \(valid: 0"):
        p.parse_output_error(b"9")


def test_parse_extended_error() -> None:
    assert p.parse_extended_error(b"16") is p.IoErrorCode.BUFFER_OVERFLOW
    assert p.parse_extended_error(b"0") is p.IoErrorCode.NONE
    with pytest.raises(HpglResponseError, match=r"ESC\.E: unknown error number 5"):
        p.parse_extended_error(b"5")


def test_parse_extended_status() -> None:
    assert p.parse_extended_status(b"8") == p.ExtendedStatus.BUFFER_EMPTY
    assert p.parse_extended_status(b"24") == p.ExtendedStatus.BUFFER_EMPTY | p.ExtendedStatus.PAUSED
    assert p.parse_extended_status(b"0") == p.ExtendedStatus(0)
    with pytest.raises(HpglResponseError, match=r"ESC\.O: malformed response b'1'"):
        p.parse_extended_status(b"1")


def test_parse_buffer_space_and_factors() -> None:
    assert p.parse_buffer_space(b"1024") == 1024
    with pytest.raises(HpglResponseError, match=r"^ESC\.B"):
        p.parse_buffer_space(b"-4")
    assert p.parse_output_factors(b"40,40") == (40, 40)
    with pytest.raises(HpglResponseError, match="OF"):
        p.parse_output_factors(b"40")


def test_parse_identification() -> None:
    assert p.parse_identification(b"7470A") == "7470A"
    assert p.parse_identification(b" DXY-1300 ") == "DXY-1300"
    for raw in (b"", b"\xfe\x01", b"A" * 40):
        with pytest.raises(HpglResponseError, match=r"^OI: malformed response"):
            p.parse_identification(raw)


# --- the carriage's speed profile --------------------------------------------------------------


def test_profile_reaching_top_speed() -> None:
    prof = TrapezoidProfile.plan(0.1, v_max=0.381, accel=19.6)
    assert prof.v_peak == pytest.approx(0.381)
    assert prof.duration == pytest.approx(0.1 / 0.381 + 0.381 / 19.6)
    assert prof.distance(prof.duration) == pytest.approx(0.1)


def test_profile_too_short_for_top_speed_is_triangular() -> None:
    prof = TrapezoidProfile.plan(0.001, v_max=0.381, accel=19.6)
    assert prof.t_cruise == 0.0
    assert prof.duration == pytest.approx(2 * math.sqrt(0.001 / 19.6))


def test_braking_profile_starts_at_speed() -> None:
    v = 0.3
    prof = TrapezoidProfile.plan(v**2 / (2 * 19.6), v_max=v, accel=19.6, v0=v)
    assert prof.speed(0.0) == pytest.approx(v)
    assert prof.duration == pytest.approx(v / 19.6)


@given(
    length=st.floats(1e-6, 0.5),
    v_max=st.floats(0.004, 0.4),
    accel=st.floats(0.5, 40.0),
)
def test_profile_is_monotone_bounded_and_ends_at_rest(
    length: float, v_max: float, accel: float
) -> None:
    prof = TrapezoidProfile.plan(length, v_max=v_max, accel=accel)
    samples = [prof.duration * i / 50 for i in range(51)]
    distances = [prof.distance(t) for t in samples]
    assert all(b >= a - 1e-12 for a, b in itertools.pairwise(distances))
    assert distances[-1] == pytest.approx(length)
    assert all(prof.speed(t) <= v_max * (1 + 1e-9) for t in samples)
    assert prof.speed(prof.duration) == 0.0
