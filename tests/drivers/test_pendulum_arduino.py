"""The pendulum rig's Arduino driver against its emulator on a real pseudo-terminal: the
protocol's commands, the 5 ms log lines, malformed lines, and a swing-up and catch through it."""

from __future__ import annotations

import itertools
import math
import os
import time
from collections.abc import Iterator

import pytest

from cellctl.control.pendulum_campaign import CampaignSpec
from cellctl.devices.drivers import load_driver
from cellctl.errors import ConfigError
from drivers.pendulum_arduino import (
    LogRecord,
    PendulumArduinoDriver,
    PendulumArduinoEmulator,
    PendulumArduinoError,
    PendulumProtocolError,
    SerialCampaign,
    format_log_line,
    parse_log_line,
)

SPEED = 20.0  # the emulated loop runs this much faster than the wall clock


@pytest.fixture
def emulator() -> Iterator[PendulumArduinoEmulator]:
    with PendulumArduinoEmulator(speed=SPEED) as emu:
        yield emu


def test_log_line_round_trip_and_malformed_lines_name_the_line() -> None:
    r = LogRecord(12, 0.06, 0.4, 3.1, 0.4001, 3.1002, 0.05, -1.25, -417, 1)
    back = parse_log_line(format_log_line(r).decode().rstrip("\r\n"))
    assert back.k == 12 and back.setpoint == -417 and back.mode == 1
    assert back.x == pytest.approx(0.4) and back.theta_dot_hat == pytest.approx(-1.25)
    assert back.current == pytest.approx(-417 * 0.0056605)
    bad = "D,12,60.0,400.000,3.10000,400.100,x,0.0500,-1.2500,-417,1"
    with pytest.raises(PendulumProtocolError, match=r"'D,12,60.0.*thetahat_rad: 'x'") as info:
        parse_log_line(bad)
    assert info.value.line == bad
    with pytest.raises(PendulumProtocolError, match="length: 3 fields"):
        parse_log_line("D,1,2")
    with pytest.raises(PendulumProtocolError, match="mode: 7"):
        parse_log_line("D,1,5.0,0,3.14,0,3.14,0,0,0,7")


def test_commands_are_answered_and_unknown_ones_refused(emulator: PendulumArduinoEmulator) -> None:
    with PendulumArduinoDriver(emulator.port) as rig:
        rig.select(swing_up="sign_based", stabiliser="smc")
        rig.reset()
        with pytest.raises(PendulumArduinoError, match="refused 'swup=9'"):
            rig.command("swup=9")
        with pytest.raises(PendulumArduinoError, match="choose from full_energy"):
            rig.select(swing_up="bang")
    assert emulator.commands[:3] == ["swup=3", "stab=3", "r"]
    assert emulator.rig.supervisor.stabiliser.name == "smc"


def test_logging_gives_a_line_every_loop_and_skips_malformed_ones(
    emulator: PendulumArduinoEmulator,
) -> None:
    with PendulumArduinoDriver(emulator.port) as rig:
        rig.reset()
        rig.set_logging(True)
        records: list[LogRecord] = []
        while not records:
            records += rig.records(timeout=0.1)
        emulator.inject_garbage(2)
        while len(records) < 100:
            records += rig.records(timeout=0.1)
        ks = [r.k for r in records]
        assert sum(b - a - 1 for a, b in itertools.pairwise(ks)) == 2  # the two bad lines
        assert rig.malformed == 2
        assert rig.last_error is not None and "D;" in rig.last_error.line
        # at rest, hanging, reset at the left stop: x reads 0, θ reads π, control off
        assert records[-1].x == 0.0 and records[-1].theta == pytest.approx(math.pi, abs=1e-5)
        assert {r.mode for r in records} == {0} and {r.setpoint for r in records} == {0}
        dt = [b.t - a.t for a, b in itertools.pairwise(records) if b.k - a.k == 1]
        assert dt and max(dt) == pytest.approx(0.005, abs=1e-4)


def test_a_swing_up_and_catch_through_the_serial_protocol(
    emulator: PendulumArduinoEmulator,
) -> None:
    spec = CampaignSpec(swing_ups=("pendulum_energy",), stabilisers=(), tip_mass_changes=(0.0,))
    results: list[dict[str, object]] = []
    campaign = SerialCampaign(spec, emulator.port, results.append)
    while not campaign.done:
        campaign.step()
    assert results[0]["swung_up"] is True
    catch = results[0]["time_to_catch_s"]
    assert isinstance(catch, float) and catch < 10.0
    assert campaign.summary()["cases"]["nominal"]["swung_up"]["pendulum_energy"] is True
    campaign.halt()
    assert emulator.commands[-1] == "0"  # control off at the end


def test_a_host_that_stops_reading_loses_whole_lines_and_still_gets_its_replies(
    emulator: PendulumArduinoEmulator,
) -> None:
    with PendulumArduinoDriver(emulator.port) as rig:
        rig.set_logging(True)
        deadline = time.monotonic() + 10.0
        while emulator.lines_dropped == 0 and time.monotonic() < deadline:
            time.sleep(0.05)  # not reading: the pty fills, then the emulator's queue
        assert emulator.lines_dropped > 0
        rig.records()
        rig.reset()  # its reply comes through behind the queued lines
        records = rig.records(timeout=0.1)
        assert rig.malformed == 0, rig.last_error  # no line torn or spliced
        assert records and all(b.k > a.k for a, b in itertools.pairwise(records))


def test_the_shared_tty_helper_is_no_driver_and_a_bad_baud_is_refused(
    emulator: PendulumArduinoEmulator,
) -> None:
    assert load_driver("pendulum_arduino").SerialCampaign is SerialCampaign
    with pytest.raises(ConfigError, match=r"no driver 'serial_tty'.*there are: \[.*'fastrak'"):
        load_driver("serial_tty")
    with pytest.raises(PendulumArduinoError, match="no termios speed for 1234 baud; choose one"):
        PendulumArduinoDriver(emulator.port, baud=1234)


@pytest.mark.parametrize(
    ("field_text", "field"),
    [
        ("inf", "x_mm"),  # before: x = inf, accepted
        ("-Infinity", "x_mm"),
        ("1e999", "x_mm"),  # digits past the float range
        ("nan", "x_mm"),
        ("1_000", "x_mm"),  # Python's literal syntax, not the firmware's
        ("١٢.٣", "x_mm"),  # non-ASCII digits
        (" 400.0", "x_mm"),
    ],
)
def test_a_number_the_firmware_never_prints_is_refused_by_field(
    field_text: str, field: str
) -> None:
    line = f"D,1,5.0,{field_text},3.14000,100.000,3.14000,0.0000,0.0000,10,1"
    with pytest.raises(PendulumProtocolError, match=rf"{field}: "):
        parse_log_line(line)


def test_an_integer_field_takes_no_python_literal() -> None:
    with pytest.raises(PendulumProtocolError, match="k: '1_000' is not an integer"):
        parse_log_line("D,1_000,5.0,400.000,3.14000,100.000,3.14000,0.0000,0.0000,10,1")


def test_a_port_that_never_sends_an_lf_does_not_grow_without_bound() -> None:
    """Before, the line buffer grew with every byte; now past MAX_LINE the bytes come back as
    one line the driver rejects as malformed, and the buffer starts again."""
    from drivers.pendulum_arduino.serial_port import MAX_LINE, LinePort

    master, slave = os.openpty()
    try:
        port = LinePort(os.ttyname(slave), 115200)
        os.write(master, b"x" * (4 * MAX_LINE))
        lines: list[str] = []
        deadline = time.monotonic() + 5.0
        while not lines and time.monotonic() < deadline:
            lines += port.read_lines(0.05)
        assert lines and lines[0].startswith("xxxx") and lines[0].endswith("…")
        with pytest.raises(PendulumProtocolError):
            parse_log_line(lines[0])
        os.write(master, b"D,ok\r\n")
        more: list[str] = []
        while "D,ok" not in more and time.monotonic() < deadline:
            more += port.read_lines(0.05)
        assert "D,ok" in more  # the port reads on, from a clean buffer
        port.close()
    finally:
        os.close(master)
        os.close(slave)
