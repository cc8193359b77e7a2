"""The fixtureless cell in one process: the tip stays on the task while the palette moves."""

from __future__ import annotations

import dataclasses

import pytest

from cellctl.fixtureless import FixturelessSetup, calibrate_with_report, run_fixtureless
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.robots import load_arm
from cellctl.sensors.tracker import TrackerSpec

ARM = load_arm("crs-a255")


def _report(motion: PaletteMotion, tracker: TrackerSpec) -> dict[str, float]:
    return run_fixtureless(ARM, FixturelessSetup(motion=motion, tracker=tracker, laps=1.0)).report()


def test_an_ideal_tracker_draws_on_a_translating_and_turning_palette_to_a_fraction_of_a_mm() -> (
    None
):
    r = _report(
        PaletteMotion(kind="arc", speed=0.05, turn_rate=0.5),
        TrackerSpec(distortion=False, jitter=False),
    )
    assert r["palette_estimate_rms_mm"] < 0.05
    assert r["tip_error_rms_mm"] < 0.3 and r["tip_error_max_mm"] < 1.0


def test_jitter_is_filtered_and_not_amplified_by_the_servo_chain() -> None:
    r = _report(PaletteMotion(kind="line", speed=0.05), TrackerSpec(distortion=False))
    assert r["palette_estimate_rms_mm"] < 0.15  # the tracker's jitter is 0.15 mm RMS
    assert r["tip_error_rms_mm"] < 0.25  # measured 0.13


def test_uncalibrated_distortion_shows_in_the_tip_as_the_trackers_static_error() -> None:
    """Without a field calibration the tip is only as good as the tracker's static accuracy
    (0.76 mm RMS): the estimate follows the distorted field, and the arm follows the estimate."""
    r = _report(PaletteMotion(kind="walk", turn_rate=0.3), TrackerSpec())
    assert r["palette_estimate_rms_mm"] == pytest.approx(1.0, abs=0.6)
    assert r["tip_error_rms_mm"] < 2.5 * r["palette_estimate_rms_mm"]


def test_the_calibrated_cell_draws_within_the_issue_targets() -> None:
    """From touching three marks on the source housing and a stop-and-go motion of the
    receiver on the tool (under 60 s in all): the source pose in the base (the seed's unknown)
    to the issue's 1 mm and 0.2°, and a field correction. With it the pen stays within 0.3 mm
    RMS and 1 mm."""
    setup = FixturelessSetup(motion=PaletteMotion(kind="arc", turn_rate=0.5), laps=1.0)
    cal, report = calibrate_with_report(ARM, setup)
    assert report.X_BS_angle_error_deg < 0.2
    assert report.X_BS_position_error_mm < 1.0
    assert report.residual_rms_mm < 0.25
    assert report.motion_seconds < 60.0
    calibrated = run_fixtureless(ARM, dataclasses.replace(setup, calibration=cal)).report()
    uncalibrated = run_fixtureless(ARM, setup).report()
    assert calibrated["tip_error_rms_mm"] < 0.3 and calibrated["tip_error_max_mm"] < 1.0
    assert calibrated["tip_error_rms_mm"] < 0.3 * uncalibrated["tip_error_rms_mm"]
