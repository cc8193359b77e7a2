"""The Fastrak driver against its emulator on a real pseudo-terminal."""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from cellctl.geometry import Array, rot_x, rot_y, rot_z, rotation_angle, transform
from drivers.fastrak import (
    EmittedRecord,
    FastrakDriver,
    FastrakEmulator,
    FastrakError,
    FastrakRecord,
    Fault,
    Units,
)
from drivers.fastrak.protocol import FIELD_NAMES

RATE = 120.0  # [Hz]
LOGGER = "cellctl.drivers.fastrak"


def moving_pose(t: float) -> Array:
    """The palette's receiver: a 5 cm circle at 0.5 Hz, turning and tilting."""
    w = 2 * math.pi * 0.5
    p = [0.30 + 0.05 * math.cos(w * t), -0.10 + 0.05 * math.sin(w * t), 0.12]
    az = math.radians(30 + 40 * math.sin(0.6 * w * t))
    el = math.radians(-20 + 10 * math.sin(w * t))
    roll = math.radians(10 * math.cos(w * t))
    return transform(rot_z(az) @ rot_y(el) @ rot_x(roll), p)


STILL = transform(rot_z(math.radians(45)) @ rot_y(math.radians(-10)), [0.3, -0.1, 0.12])


def still_pose(t: float) -> Array:
    return STILL


@pytest.fixture
def emulator() -> Iterator[FastrakEmulator]:
    with FastrakEmulator(moving_pose) as emu:
        yield emu


@pytest.fixture
def tracker(emulator: FastrakEmulator) -> Iterator[FastrakDriver]:
    with FastrakDriver(emulator.port, units="cm") as drv:
        yield drv


def truth_of(record: FastrakRecord, history: list[EmittedRecord]) -> EmittedRecord:
    """The emitted record this record was parsed from: the one near its stamp that it equals.

    Matched by value, not by the nearest stamp alone: a stamp is late by however long the
    reader thread waited to be scheduled, which on a loaded machine can exceed half a period.
    """
    near = [e for e in history if abs(e.t_sample - record.stamp) < 0.1]
    assert near, "no emitted record within 0.1 s of the record's stamp"

    def mismatch(e: EmittedRecord) -> float:
        dp = np.abs(record.position_m - e.X_SR[:3, 3]).max() / e.units.metres
        da = np.abs(np.degrees(record.euler_rad) - e.euler_deg).max()
        return float(max(dp, da))

    return min(near, key=mismatch)


def assert_matches_truth(record: FastrakRecord, truth: EmittedRecord) -> None:
    """Equal to the truth to the ASCII resolution: 0.01 of the unit, 0.01°."""
    half_step_m = 0.005 * truth.units.metres + 1e-9
    np.testing.assert_allclose(record.position_m, truth.X_SR[:3, 3], rtol=0, atol=half_step_m)
    np.testing.assert_allclose(
        np.degrees(record.euler_rad), truth.euler_deg, rtol=0, atol=0.005 + 1e-9
    )
    # The pose itself: three angles each within 0.005° turn it by well under 0.01°.
    error = float(rotation_angle(record.R_SR().T @ truth.X_SR[:3, :3]))
    assert math.degrees(error) < 0.01


def wait_until(condition: object, timeout: float = 1.0) -> bool:
    assert callable(condition)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.005)
    return bool(condition())


def test_open_configures_the_device(emulator: FastrakEmulator, tracker: FastrakDriver) -> None:
    assert emulator.commands[:5] == ["c", "u", "F", "O1,2,4,1", "S"]
    assert emulator.units is Units.CENTIMETERS
    assert emulator.ascii and not emulator.continuous
    assert emulator.output_items == (2, 4, 1)
    assert tracker.status().units is Units.CENTIMETERS
    assert tracker.stats.malformed == 0


def test_continuous_stream_at_120_hz(emulator: FastrakEmulator, tracker: FastrakDriver) -> None:
    tracker.start()
    assert wait_until(lambda: emulator.continuous)
    assert tracker.read(timeout=0.5) is not None  # the stream is up
    t0 = time.monotonic()
    records = list(tracker.records(until=t0 + 1.0))
    elapsed = time.monotonic() - t0
    stamps = np.array([r.stamp for r in records])
    assert np.all(np.diff(stamps) > 0)
    by_count = len(records) / elapsed
    by_stamps = (len(records) - 1) / (stamps[-1] - stamps[0])
    assert by_count == pytest.approx(RATE, rel=0.10)
    assert by_stamps == pytest.approx(RATE, rel=0.10)
    assert np.median(np.diff(stamps)) == pytest.approx(1 / RATE, rel=0.10)
    assert tracker.stats.malformed == 0


def test_records_are_the_true_poses(emulator: FastrakEmulator, tracker: FastrakDriver) -> None:
    tracker.start()
    records = list(tracker.records(until=time.monotonic() + 0.4))
    history = emulator.history
    assert len(records) > 30
    stamp_errors = []
    for record in records:
        truth = truth_of(record, history)
        assert_matches_truth(record, truth)
        stamp_errors.append(record.stamp - truth.t_sample)
    # Stamps are when the field was sampled: arrival less latency and the time on the wire,
    # late only by the reader's scheduling delay.
    stamp_errors_ms = 1e3 * np.array(stamp_errors)
    assert abs(float(np.median(stamp_errors_ms))) < 1.5
    assert float(np.percentile(stamp_errors_ms, 90)) < 0.5e3 / RATE
    np.testing.assert_allclose(
        records[-1].X_SR()[:3, 3], truth_of(records[-1], history).X_SR[:3, 3], atol=5e-5
    )


def test_unit_switch_changes_the_numbers_not_the_metres() -> None:
    with FastrakEmulator(still_pose) as emu, FastrakDriver(emu.port, units="cm") as drv:
        in_cm = drv.poll()
        line_cm = emu.history[-1].line
        drv.set_units("in")
        assert emu.units is Units.INCHES and drv.units is Units.INCHES
        in_in = drv.poll()
        line_in = emu.history[-1].line
        drv.set_units(Units.CENTIMETERS)
        back = drv.poll()
    # The device's numbers: 30.00 cm = 11.81 in, −10.00 cm = −3.94 in, 12.00 cm = 4.72 in.
    assert line_cm.startswith(b"01   30.00 -10.00  12.00")
    assert line_in.startswith(b"01   11.81  -3.94   4.72")
    assert line_cm[24:] == line_in[24:]  # the angles do not change
    np.testing.assert_allclose(in_cm.position_m, STILL[:3, 3], atol=0.005 * 0.01 + 1e-9)
    np.testing.assert_allclose(in_in.position_m, STILL[:3, 3], atol=0.005 * 0.0254 + 1e-9)
    np.testing.assert_allclose(back.position_m, in_cm.position_m, atol=1e-12)


def test_unit_switch_while_streaming(emulator: FastrakEmulator, tracker: FastrakDriver) -> None:
    tracker.start()
    assert tracker.read(timeout=0.5) is not None
    tracker.set_units("in")
    assert tracker.streaming and emulator.units is Units.INCHES
    assert wait_until(lambda: emulator.continuous)
    records = list(tracker.records(until=time.monotonic() + 0.2))
    history = emulator.history
    units = [truth_of(r, history).units for r in records]
    assert units[-1] is Units.INCHES  # (the first may be centimetre records read late)
    for record in records:
        assert_matches_truth(record, truth_of(record, history))
    assert tracker.stats.malformed == 0


def test_single_record_poll(emulator: FastrakEmulator, tracker: FastrakDriver) -> None:
    before = time.monotonic()
    record = tracker.poll()
    assert emulator.commands[-1] == "P"
    assert before - 0.01 < record.stamp < time.monotonic()
    assert_matches_truth(record, truth_of(record, emulator.history))
    assert tracker.last_stamp == record.stamp
    # One record only: nothing streams, and poll's record is not read twice.
    assert tracker.read(timeout=0.1) is None
    assert emulator.sent_records == 1
    tracker.start()
    with pytest.raises(FastrakError, match="stop"):
        tracker.poll()


def test_malformed_lines_are_counted_logged_and_skipped(
    emulator: FastrakEmulator, tracker: FastrakDriver, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, logger=LOGGER)
    tracker.start()
    assert tracker.read(timeout=0.5) is not None
    emulator.inject(Fault.GARBAGE, 3)
    emulator.inject(Fault.TRUNCATED, 2)
    emulator.inject(Fault.CORRUPT, 2)
    records = list(tracker.records(until=time.monotonic() + 0.3))
    assert emulator.sent_faults == 7
    stats = tracker.stats
    assert stats.malformed == 7
    warnings = [
        r.getMessage() for r in caplog.records if "malformed Fastrak line" in r.getMessage()
    ]
    assert len(warnings) == 7
    fields = [w.split(": ")[2] for w in warnings]
    assert fields.count("encoding") + fields.count("record type") == 3  # the garbage
    assert fields.count("length") == 2  # the truncated records
    assert sum(f in FIELD_NAMES for f in fields) == 2  # the corrupted digits, by field name
    # Nothing malformed became a record: every record is a true pose.
    history = emulator.history
    for record in records:
        assert_matches_truth(record, truth_of(record, history))
    tracker.stop()
    # Every valid record came through (one sent just before the stop may still be arriving).
    assert wait_until(lambda: tracker.stats.records == emulator.sent_records)


def test_a_stall_shows_in_the_stamps(emulator: FastrakEmulator, tracker: FastrakDriver) -> None:
    tracker.start()
    assert tracker.read(timeout=0.5) is not None
    time.sleep(0.05)
    assert tracker.age() < 0.03  # fresh: one period plus latency, with scheduling slack
    emulator.stall(0.3)
    time.sleep(0.15)
    stamp = tracker.last_stamp
    assert stamp is not None
    assert tracker.age() > 0.1  # the caller sees the stall
    time.sleep(0.05)
    assert tracker.last_stamp == stamp  # nothing new during the stall
    assert tracker.age(now=stamp + 1.0) == pytest.approx(1.0)
    time.sleep(0.2)  # the stall is over
    assert tracker.age() < 0.03
    assert tracker.stats.malformed == 0


def test_close_stops_the_stream_and_closes_the_pty(emulator: FastrakEmulator) -> None:
    tracker = FastrakDriver(emulator.port).open()
    tracker.start()
    assert tracker.read(timeout=0.5) is not None
    tracker.close()
    assert not tracker.is_open
    assert emulator.commands[-1] == "c"
    assert wait_until(lambda: not emulator.continuous)
    assert not any(t.name.startswith("fastrak-reader") for t in threading.enumerate())
    sent = emulator.sent_records
    time.sleep(0.1)
    assert emulator.sent_records == sent  # the device stopped streaming
    tracker.close()  # twice is fine
    unread = 0  # what had arrived before the close is still there to be read, then nothing
    while tracker.read(timeout=0.01) is not None:
        unread += 1
    assert unread < 10
    port = emulator.port
    emulator.close()
    assert emulator.closed
    assert not os.path.exists(port)  # the pseudo-terminal is gone
    with pytest.raises(FastrakError, match="cannot open serial port"):
        FastrakDriver(port).open()


def test_device_hanging_up_is_an_error_not_silence() -> None:
    emulator = FastrakEmulator(moving_pose).start()
    with FastrakDriver(emulator.port) as tracker:
        tracker.start()
        assert tracker.read(timeout=0.5) is not None
        emulator.close()
        with pytest.raises(FastrakError, match="hung up"):
            while tracker.read(timeout=1.0) is not None:
                pass


def test_error_code_in_records_is_kept_and_logged(
    emulator: FastrakEmulator, tracker: FastrakDriver, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, logger=LOGGER)
    emulator.set_error_code("E")
    record = tracker.poll()
    assert record.status == "E" and not record.ok
    assert any("error code 'E'" in r.getMessage() for r in caplog.records)


def test_open_fails_clearly(tmp_path: object) -> None:
    with pytest.raises(FastrakError, match="cannot open serial port '/nonexistent/tty'"):
        FastrakDriver("/nonexistent/tty").open()
    with pytest.raises(FastrakError, match="not a tty"):
        FastrakDriver("/dev/null").open()
    # A terminal with nothing answering on it.
    master, slave = os.openpty()
    try:
        silent = FastrakDriver(os.ttyname(slave), reply_timeout=0.2)
        with pytest.raises(FastrakError, match="no status record"):
            silent.open()
        assert not silent.is_open
    finally:
        os.close(master)
        os.close(slave)


def test_slow_baud_rate_warns_and_limits_the_rate(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.WARNING, logger=LOGGER)
    with (
        FastrakEmulator(moving_pose, baud=9600) as emu,
        FastrakDriver(emu.port, baud=9600) as tracker,
    ):
        assert any("at most 20 records/s" in r.getMessage() for r in caplog.records)
        tracker.start()
        assert tracker.read(timeout=0.5) is not None
        # The line's limit, 9600 baud over 47 bytes of 10 bits: never passed in any window,
        # reached in the best of four (a loaded machine starves the emulator in some).
        limit, rates = 9600 / 470, []
        for _ in range(4):
            t0 = time.monotonic()
            records = list(tracker.records(until=t0 + 0.5))
            rates.append(len(records) / (time.monotonic() - t0))
            assert rates[-1] <= 1.15 * limit, rates
            if rates[-1] >= 0.85 * limit:
                break
        assert max(rates) == pytest.approx(limit, rel=0.15), rates
        assert tracker.stats.malformed == 0
