"""The LPS drawing study: both runs on a shortened task, the cell file's schema, the entry point."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cellctl.errors import ConfigError
from cellctl.study.lps_drawing import (
    ESTIMATORS,
    MIN_CONTACT_SHARE,
    EstimatorSpec,
    LpsDrawingSetup,
    _figures,
    run_setup,
)
from cellctl.study.lps_drawing_config import parse_lps_drawing
from cellctl.study.lps_drawing_run import CELLS_DIR, load_cell_tables, run_lps_drawing
from cellctl.study.lps_drawing_truth import Miscalibration

CELL = CELLS_DIR / "lps-drawing.toml"
SHORT = 1.6  # [s] of task time: the approach and the first 1.1 s of the ellipse


@pytest.fixture(scope="module")
def short_run() -> dict[str, Any]:
    tables = load_cell_tables(CELL)
    tables["cell"]["duration_s"] = SHORT
    return run_lps_drawing(tables, base_dir=CELL.parent, source=str(CELL), traces=True)


def test_sensor_based_control_beats_the_miscalibrated_model(short_run: dict[str, Any]) -> None:
    r = short_run
    assert r["sensor_based_rms_mm"] <= 0.3
    # The cell's waist and shoulder zeros put the model's ink millimetres off in the plane (about
    # 3 mm; the shoulder-only example gives 0.8 mm on this short task).
    assert r["model_based_rms_mm"] >= 2.0
    assert r["model_based_rms_3d_mm"] > r["model_based_rms_mm"]
    assert r["model_based_rms_mm"] > 10 * r["sensor_based_rms_mm"]
    assert r["force_rms_n"] <= 0.2
    # The model presses its commanded depth at the wrong height: millimetres off, newtons off.
    assert r["model_based_force_rms_n"] > 1.0
    assert r["sensor_based_contact_fraction"] == 1.0
    assert r["jacobian_error_max_after_1s"] <= 0.05
    assert all(r["targets"].values()), r["targets"]


def test_the_jacobian_starts_unknown_and_is_learnt(short_run: dict[str, Any]) -> None:
    s = short_run["traces"]["sensor"]
    t, e = s["jacobian_t"], s["jacobian_error"]
    assert e[0] == pytest.approx(1.0)  # it starts from zero: nothing known
    assert e[t >= 1.0].max() <= 0.05


def test_the_report_sets_the_prior_alone_beside_the_estimate(short_run: dict[str, Any]) -> None:
    """On the committed cell the model prior (turned by the exploration's rotation) is already
    within 1 %; the estimate is no worse than it, and the report says both."""
    r = short_run
    assert r["estimator"] == "model+correction"
    assert r["jacobian_prior_error_max_after_1s"] < 0.01
    assert r["jacobian_error_max_after_1s"] < 0.01
    assert r["jacobian_error_median_after_1s"] <= r["jacobian_prior_error_median_after_1s"]


def test_estimation_beats_a_wrong_prior() -> None:
    """The pen 15 mm shorter than the robot file says (a holder mounted off): the model prior
    is about 4 % off, and the estimate from the motion must do clearly better."""
    tables = load_cell_tables(CELL)
    tables["cell"]["duration_s"] = SHORT
    tables["miscalibration"]["d5_mm"] = -15.0
    r = run_lps_drawing(tables, base_dir=CELL.parent, source=str(CELL))
    prior_max, prior_median = (
        r["jacobian_prior_error_max_after_1s"],
        r["jacobian_prior_error_median_after_1s"],
    )
    assert prior_median > 0.03
    assert r["jacobian_error_median_after_1s"] < 0.85 * prior_median, r
    assert r["jacobian_error_max_after_1s"] < 0.9 * prior_max, r
    assert r["stopped"] is None and r["model_based_contact_fraction"] == 0.0  # it never inks


def test_the_ink_is_where_the_pen_touches_the_paper() -> None:
    """Pen down all along, in contact for the first tenth only: the ink error is that tenth's,
    not the hovering nine tenths', and the contact share says 0.1."""
    n = 100
    tip = np.zeros((n, 3))
    tip[10:, 0] = 0.001  # hovering 1 mm off the path
    trace = {
        "t": np.arange(n) * 1e-3,
        "tip_P": tip,
        "path_P": np.zeros((n, 3)),
        "pen_down": np.ones(n, dtype=bool),
        "force": np.where(np.arange(n) < 10, 1.0, 0.0),
    }
    f = _figures(trace, 1.0, 0.0)
    assert f["contact_fraction"] == pytest.approx(0.1)
    assert f["rms_mm"] == 0.0 and f["max_mm"] == 0.0
    assert f["force_rms_n"] == pytest.approx(math.sqrt(0.9))
    trace["force"] = np.zeros(n)  # never in contact: no ink to measure
    f = _figures(trace, 1.0, 0.0)
    assert f["contact_fraction"] == 0.0 and math.isnan(f["rms_mm"])


def test_the_contact_share_is_of_the_pen_down_samples_after_the_settle() -> None:
    """As the docs define it: of the pen-down samples after settle_s (those the force figures
    count), the share with the pen on the paper. Contact while the pen is meant to be up, and
    the settle's samples, count for nothing."""
    n = 100
    down = np.arange(n) >= 20  # pen up for the first 20 samples (in contact all the same)
    force = np.where((np.arange(n) < 20) | (np.arange(n) >= 40), 1.0, 0.0)  # off in 20..39
    trace = {
        "t": np.arange(n) * 1e-3,
        "tip_P": np.zeros((n, 3)),
        "path_P": np.zeros((n, 3)),
        "pen_down": down,
        "force": force,
    }
    assert _figures(trace, 1.0, 0.0)["contact_fraction"] == pytest.approx(60 / 80)
    # A settle of 10 ms from the first pen-down sample (20 ms) drops samples 20..29.
    assert _figures(trace, 1.0, 0.0095)["contact_fraction"] == pytest.approx(60 / 70)


def test_a_pen_that_barely_touches_fails_the_targets() -> None:
    """A force sensor reading 5 N too high: the servo holds the pen off the paper."""
    tables = load_cell_tables(CELL)
    tables["cell"]["duration_s"] = SHORT
    tables["force_sensor"]["bias_n"] = 5.0
    r = run_lps_drawing(tables, base_dir=CELL.parent, source=str(CELL))
    assert r["sensor_based_contact_fraction"] < 0.1
    assert not r["targets"][f"sensor_based_contact_fraction >= {MIN_CONTACT_SHARE}"]
    assert not all(r["targets"].values())


def test_model_based_is_accurate_on_a_calibrated_arm() -> None:
    """Without the miscalibration the model-based mapping draws well: its error in the study is
    the miscalibration's, not the mapping's."""
    tables = load_cell_tables(CELL)
    tables["cell"]["duration_s"] = SHORT
    tables["miscalibration"] = {
        "a2_mm": 0.0,
        "a3_mm": 0.0,
        "d5_mm": 0.0,
        "joint_offset_deg": [0.0] * 5,
    }
    setup = parse_lps_drawing(tables, source=str(CELL), base_dir=CELL.parent)
    assert setup.world.miscalibration == Miscalibration(0.0, 0.0, 0.0, 0.0, (0.0,) * 5)
    r = run_setup(setup)["report"]
    assert r["model_based_rms_mm"] < 0.3
    # k̂ = 800 N/m against the true 1000: the model presses 1.25 mm, 1.25 N.
    assert r["model_based_force_rms_n"] == pytest.approx(0.25, abs=0.1)


def test_the_report_is_json_and_repeatable() -> None:
    tables = load_cell_tables(CELL)
    tables["cell"]["duration_s"] = 0.8
    a = run_lps_drawing(tables, base_dir=CELL.parent)
    b = run_lps_drawing(tables, base_dir=CELL.parent)
    json.dumps(a)
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b


def test_the_cell_file_parses_to_its_documented_values() -> None:
    setup = parse_lps_drawing(load_cell_tables(CELL), base_dir=CELL.parent)
    m = setup.world.miscalibration
    assert (m.a2, m.a3, m.d5) == pytest.approx((0.003, -0.002, 0.002))
    # The waist's and the shoulder's encoder zeros, 0.5° each.
    assert m.joint_offset == pytest.approx((math.radians(0.5),) * 2 + (0.0,) * 3)
    assert load_cell_tables(CELL)["cell"]["study"] == "lps-drawing"  # what `cellctl run` reads
    X_BS = setup.world.X_BS
    assert X_BS[:3, 3] == pytest.approx([0.30, -0.45, 0.60])
    assert math.atan2(X_BS[1, 0], X_BS[0, 0]) == pytest.approx(math.radians(35.0))
    assert setup.world.motion.kind == "arc"
    assert setup.world.motion.turn_amplitude == pytest.approx(math.radians(15.0))
    assert setup.world.tip_lps.noise_m == pytest.approx(0.03e-3)
    assert setup.world.palette_lps.noise_point_m == pytest.approx(0.03e-3)
    assert setup.servo.stiffness_estimate == 800.0
    assert Path(setup.task).is_file()
    # An empty file is the defaults.
    defaults = parse_lps_drawing({})
    assert defaults.estimator == LpsDrawingSetup().estimator
    np.testing.assert_allclose(defaults.world.X_BS, LpsDrawingSetup().world.X_BS)


def test_the_cell_file_says_which_estimators_read_window() -> None:
    """The comment on [estimator] window names every kind whose estimator is built on it (it had
    said "windowed+model only": plain windowed reads it, and model+correction until the
    exploration has fitted its model)."""
    readers = {
        kind
        for kind in ESTIMATORS
        if getattr(EstimatorSpec(kind=kind, window=7).build(np.zeros((3, 5))), "window", 0) == 7
    }
    line = next(
        line for line in CELL.read_text(encoding="utf-8").splitlines() if line.startswith("window")
    )
    named = set(re.findall(r"[a-z+]+", line.partition("#")[2]))
    assert readers <= named and "only" not in named, line


@pytest.mark.parametrize(
    ("tables", "match"),
    [
        ({"servos": {}}, r"unknown table.*servos.*valid: cell"),
        ({"servo": {"gain": 1.0}}, r"\[servo\] gain: unknown key; valid: .*position_gain"),
        ({"estimator": {"kind": "kalman"}}, r"estimator kind 'kalman'; valid: model\+correction"),
        ({"plotter": {"motion": {"kind": "spin"}}}, r"\[plotter.motion\] kind: 'spin'; valid"),
        ({"lps": {"rate_hz": "fast"}}, r"\[lps\] rate_hz: expected a number"),
        ({"world": {"X_BS": {"xyz": [0, 0, 0]}}}, r"\[world.X_BS\] xyz: unknown key"),
        (
            {"miscalibration": {"joint_offset_deg": [0.5]}},
            r"joint_offset_deg: expected a list of 5",
        ),
        ({"lps": {"rate_hz": 300.0}}, r"must divide the servo rate"),
        ({"contact": {"stiffness": -1.0}}, r"x.toml: \[contact\] stiffness: must be > 0, got -1"),
        ({"cell": {"study": "plotter"}}, r"\[cell\] study: 'plotter'; valid: 'lps-drawing'"),
        ({"cell": {"study": 6}}, r"\[cell\] study: expected a string"),
    ],
)
def test_bad_cell_tables_are_named(tables: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_lps_drawing(tables, source="x.toml")


@pytest.mark.parametrize(
    ("tables", "match"),
    [
        # Each had given a message about something else, or none at all (the review's list).
        ({"lps": {"latency_s": 0.2}}, r"\[lps\] latency_s: must be within \[0, 0.15\], got 0.2"),
        (
            {"exploration": {"duration_s": 0.11, "ramp_s": 0.05}},
            r"\[exploration\] duration_s: 0.11 s at \[lps\] rate_hz 200 gives 12 LPS samples",
        ),
        ({"exploration": {"duration_s": 0.0}}, r"\[exploration\] duration_s: must be > 0, got 0"),
        ({"exploration": {"duration_s": 0.15}}, r"duration_s: 0.15 s must exceed twice ramp_s"),
        ({"cell": {"duration_s": -1.0}}, r"\[cell\] duration_s: must be > 0, got -1"),
        ({"cell": {"start_s": -5.0}}, r"\[cell\] start_s: must be within \[0, inf\], got -5"),
        ({"servo": {"force_setpoint": 0.0}}, r"\[servo\] force_setpoint: must be > 0, got 0"),
        ({"servo": {"force_setpoint": 500.0}}, r"force_setpoint: 500 N .* presses 625 mm into"),
        ({"miscalibration": {"a2_mm": 500.0}}, r"\[miscalibration\] a2_mm: must be within \[-50"),
        ({"contact": {"stiffness": 0.0}}, r"\[contact\] stiffness: must be > 0, got 0"),
        ({"estimator": {"window": 0}}, r"\[estimator\] window: must be ≥ 1, got 0"),
        (
            {"estimator": {"forgetting": 5.0}},
            r"\[estimator\] forgetting: must be within \[0.5, 1\]",
        ),
        (
            {"exploration": {"amplitude_deg": [90.0] * 5}},
            r"\[exploration\] amplitude_deg: every entry must be within \[0, 5\]",
        ),
        ({"servo": {"dither_hz": [-3.0, 1e6]}}, r"\[servo\] dither_hz: every entry must be within"),
        ({"robot": {"bandwidth_hz": 0.0}}, r"\[robot\] bandwidth_hz: must be within \[0.5, 100\]"),
        ({"servo": {"max_correction_speed": 0.0}}, r"\[servo\] max_correction_speed: must be > 0"),
        ({"servo": {"stiffness_estimate": 0.0}}, r"\[servo\] stiffness_estimate: must be > 0"),
        ({"guard": {"max_innovation_mm": -1.0}}, r"\[guard\] max_innovation_mm: must be > 0"),
    ],
)
def test_out_of_range_values_name_the_file_table_and_key(
    tables: dict[str, Any], match: str
) -> None:
    with pytest.raises(ConfigError, match=r"^x.toml: .*" + match):
        parse_lps_drawing(tables, source="x.toml")


def test_a_long_lps_latency_runs() -> None:
    """0.1 s of LPS latency had failed on a 64-sample force buffer, blaming the force rate."""
    tables = load_cell_tables(CELL)
    tables["cell"]["duration_s"] = 0.7
    tables["lps"]["latency_s"] = 0.1
    r = run_lps_drawing(tables, base_dir=CELL.parent, source=str(CELL))
    assert r["stopped"] is not None  # the late sensor leaves the path, and the guard says so


JACOBIAN_FIGURES = (
    "jacobian_error_max_after_1s",
    "jacobian_error_median_after_1s",
    "jacobian_prior_error_max_after_1s",
    "jacobian_prior_error_median_after_1s",
)


def test_a_long_exploration_gives_finite_prior_figures() -> None:
    """A 1.5 s exploration fits the prior at its fade-out, 1.4 s: the prior's figures after 1 s
    had been NaN (the max and median of samples without it)."""
    tables = load_cell_tables(CELL)
    tables["cell"]["duration_s"] = 0.8  # the task runs to 2.3 s
    tables["exploration"] = {"duration_s": 1.5}
    r = run_lps_drawing(tables, base_dir=CELL.parent, source=str(CELL))
    assert all(math.isfinite(r[key]) for key in JACOBIAN_FIGURES), r


def test_a_task_that_ends_with_its_exploration_is_refused() -> None:
    """A 3 s exploration on a task that ends at 2.3 s leaves no sample to judge the prior by."""
    tables = load_cell_tables(CELL)
    tables["cell"]["duration_s"] = 0.8
    tables["exploration"] = {"duration_s": 3.0}
    with pytest.raises(ConfigError, match=r"the task ends at 2.3 s .* before 3.02 s: .*"):
        run_lps_drawing(tables, base_dir=CELL.parent, source=str(CELL))


def test_the_study_key_is_accepted() -> None:
    """`cellctl run` dispatches on [cell] study; the schema takes it and nothing else changes."""
    tables = load_cell_tables(CELL)
    del tables["cell"]["study"]
    without = parse_lps_drawing(tables, base_dir=CELL.parent)
    tables["cell"]["study"] = "lps-drawing"
    # repr: the setup holds numpy frames, which == does not compare to one bool.
    assert repr(parse_lps_drawing(tables, base_dir=CELL.parent)) == repr(without)


def test_the_figure_is_drawn(short_run: dict[str, Any], tmp_path: Path) -> None:
    from cellctl.study.lps_drawing_plot import plot_lps_drawing

    out = tmp_path / "sensor-control.png"
    plot_lps_drawing(short_run["traces"], short_run, out)
    assert out.stat().st_size > 30_000


def test_the_command_writes_its_report_and_names_bad_files(tmp_path: Path) -> None:
    from cellctl.study.lps_drawing_run import main

    text = CELL.read_text(encoding="utf-8").replace("settle_s = 0.0", "duration_s = 0.8")
    cell = tmp_path / "short.toml"
    cell.write_text(text.replace('"tasks/ellipse.toml"', f'"{CELL.parent / "tasks/ellipse.toml"}"'))
    report = tmp_path / "R.json"
    assert main([str(cell), "--report", str(report), "--quiet"]) == 0
    assert json.loads(report.read_text())["sensor_based_rms_mm"] < 0.3
    bad = tmp_path / "bad.toml"
    bad.write_text("[servo]\nforce = 1\n")
    assert main([str(bad), "--quiet"]) == 2
