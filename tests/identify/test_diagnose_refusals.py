"""The workflow's honesty at its edges: a model that diverges is refused by name, and a model
that explains nothing is never said to explain the data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cellctl.cli import main
from cellctl.effects import AxisModel, Delay, TorqueSaturation, Viscous
from cellctl.errors import ConfigError
from cellctl.identify.diagnose import EXPLAINED_GAP, RunsTooShortError, diagnose
from cellctl.identify.runs import Run, save_run
from cellctl.identify.synthetic import Excitation, closed_loop_run

TRUTH = AxisModel(
    name="rig",
    input="volts",
    coordinate="angle",
    inertia=0.01,
    gain=1.0,
    effects=(Viscous(b=0.02),),
)


@pytest.fixture(scope="module")
def run_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("refusals") / "run.csv"
    run = closed_loop_run(TRUTH, excitation=Excitation(seconds=8.0), name="run")
    save_run(run, path, "volts", "angle")
    return path


def _diagnose(model: AxisModel, run_csv: Path) -> tuple[int, Path]:
    model_file, report = (
        run_csv.parent / f"{model.name}.toml",
        run_csv.parent / f"{model.name}.json",
    )
    model.save(model_file)
    code = main(["model", "diagnose", str(model_file), str(run_csv), "--json", str(report)])
    return code, report


def test_a_model_whose_simulation_diverges_is_refused_by_name(
    run_csv: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Inertia 1e-6 of the truth (a unit slip): the windows overflow. Before, the gap was NaN and
    the verdict "the model explains the data", in a report that was not valid JSON."""
    code, report = _diagnose(TRUTH.replace(name="slipped", inertia=1e-8), run_csv)
    assert code == 2
    err = capsys.readouterr().err
    assert "model slipped: its simulation diverges" in err and "inertia 1e-08" in err
    assert not report.exists()


def test_a_model_that_cannot_move_the_axis_is_not_said_to_explain_it(run_csv: Path) -> None:
    """A stall torque of 0: the model predicts rest, no better than keep going, and no move of
    the library gives the actuator its torque back. Before, the verdict read "named: " with
    nothing after it (the viscous term, which did nothing either, was dropped)."""
    stalled = TRUTH.replace(
        name="stalled", effects=(Viscous(b=0.02), TorqueSaturation(tau_max=0.0, v_max=1.0))
    )
    code, report_file = _diagnose(stalled, run_csv)
    assert code == 0
    report = json.loads(report_file.read_text(encoding="utf-8"))  # strict JSON: no NaN
    assert report["named"] == []
    assert report["gap_after"] >= EXPLAINED_GAP
    assert report["verdict"].startswith("nothing named, but the model does not explain the data")


def test_the_true_model_still_explains_the_data(run_csv: Path) -> None:
    code, report_file = _diagnose(TRUTH, run_csv)
    report = json.loads(report_file.read_text(encoding="utf-8"))
    assert code == 0 and report["gap_after"] < EXPLAINED_GAP
    assert report["verdict"].startswith(
        "the model explains the data: nothing these runs resolve is missing (gap "
    )


@pytest.mark.parametrize(("input_column", "coordinate"), [("angle", "angle"), ("t", "angle")])
def test_a_model_must_name_two_data_columns(input_column: str, coordinate: str) -> None:
    with pytest.raises(ConfigError, match="must name two different columns"):
        TRUTH.replace(input=input_column, coordinate=coordinate)


def _expect_refusal(argv: list[str], capsys: pytest.CaptureFixture[str], message: str) -> None:
    assert main(["model", "diagnose", *argv]) == 2
    assert message in capsys.readouterr().err


@pytest.fixture(scope="module")
def model_file(run_csv: Path) -> Path:
    path = run_csv.parent / "truth.toml"
    TRUTH.save(path)
    return path


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--window", "nan"], "window_s (--window): must be finite and > 0, got nan"),
        (["--block", "0"], "block_s (--block): must be finite and > 0, got 0.0"),
        (["--window", "0.0005"], "the shooting window (0.0005 s) is 0 sample(s)"),
    ],
)
def test_nonsense_options_are_refused_by_name(
    model_file: Path,
    run_csv: Path,
    capsys: pytest.CaptureFixture[str],
    options: list[str],
    message: str,
) -> None:
    """Before, --window nan and --block 0 raised from numpy, and a window shorter than a sample
    was silently taken as 2 samples while the report's metric still said its length."""
    report = run_csv.parent / "options.json"
    _expect_refusal(
        [str(model_file), str(run_csv), "--json", str(report), *options], capsys, message
    )


def test_a_run_too_short_for_the_derivatives_is_refused(
    model_file: Path, run_csv: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    short = tmp_path / "short.csv"
    short.write_text("\n".join(run_csv.read_text(encoding="utf-8").splitlines()[:12]) + "\n")
    argv = [str(model_file), str(short), "--json", str(tmp_path / "r.json")]
    _expect_refusal(argv, capsys, "the derivatives' window alone is")


def test_a_run_without_motion_is_refused(
    model_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """An axis that never moves gives the fits nothing; before, an IndexError from numpy."""
    still = tmp_path / "still.csv"
    still.write_text("t,volts,angle\n" + "".join(f"{k * 1e-3:.3f},0.01,0.5\n" for k in range(8000)))
    argv = [str(model_file), str(still), "--json", str(tmp_path / "r.json")]
    _expect_refusal(
        argv,
        capsys,
        "0 samples of motion in the fit blocks, fewer than 100: the axis must move in several "
        "1 s blocks of each run (longer runs, or a shorter --block)",
    )


def test_a_run_that_is_not_utf8_is_refused_naming_the_line(
    model_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    latin = tmp_path / "latin.csv"
    latin.write_bytes(b"# caf\xe9\nt,volts,angle\n0.0,0.0,0.0\n")
    argv = [str(model_file), str(latin), "--json", str(tmp_path / "r.json")]
    _expect_refusal(argv, capsys, f"{latin}:1: not UTF-8 text")


def test_an_output_that_cannot_be_written_is_refused_before_the_work(
    model_file: Path, run_csv: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Before, a FileNotFoundError after the whole diagnosis had run."""
    (tmp_path / "f").touch()
    blocked = tmp_path / "f" / "fixed.toml"  # under a file: no folder can be made there
    argv = [
        str(model_file),
        str(run_csv),
        "--json",
        str(tmp_path / "r.json"),
        "--out",
        str(blocked),
    ]
    _expect_refusal(argv, capsys, f"--out {blocked}: {tmp_path / 'f'} is a file, not a folder")
    assert not (tmp_path / "r.json").exists()


def test_outputs_in_folders_yet_to_be_made_are_written(
    model_file: Path, run_csv: Path, tmp_path: Path
) -> None:
    report, fixed = tmp_path / "new" / "r.json", tmp_path / "other" / "fixed.toml"
    argv = ["model", "diagnose", str(model_file), str(run_csv), "--json", str(report)]
    assert main([*argv, "--out", str(fixed)]) == 0
    assert report.is_file() and fixed.is_file()


def test_a_missing_recording_is_refused_by_name(
    model_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gone = tmp_path / "gone.mcap"
    argv = [str(model_file), "--recording", str(gone), "--axis", "robot.j1"]
    _expect_refusal([*argv, "--json", str(tmp_path / "r.json")], capsys, "cannot read recording")


def test_a_model_with_a_huge_inertia_still_gets_a_strict_json_report(run_csv: Path) -> None:
    """Inertia 1e300: the residual's squares overflowed and every disagreement share was NaN,
    written into the report as NaN (not JSON). Now the shares are of the scaled residual."""
    code, report_file = _diagnose(TRUTH.replace(name="heavy", inertia=1e300), run_csv)
    assert code == 0
    report = json.loads(report_file.read_text(encoding="utf-8"), parse_constant=_refuse)
    assert report["disagreement"]
    assert all(0.0 <= d["share"] <= 1.0 for d in report["disagreement"])


def _refuse(constant: str) -> float:
    raise AssertionError(f"{constant} in a JSON report")


def test_a_delay_as_long_as_the_run_is_refused(
    run_csv: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Before, a 100 s delay on a 3.5 s run held the input at its first value, and the
    diagnosis named a gain of 0.00056."""
    late = TRUTH.replace(name="late", effects=(Viscous(b=0.02), Delay(seconds=100.0)))
    code, report = _diagnose(late, run_csv)
    assert code == 2 and not report.exists()
    assert (
        "model late: its input delay (100 s) is half of run run (7.999 s)"
        in capsys.readouterr().err
    )


def test_the_librarys_refusal_of_short_runs_names_no_command_line_option() -> None:
    """diagnose() cannot know the caller's options: it names its own (DiagnoseOptions.block_s),
    where it had advised model diagnose's --block to every caller."""
    n = 6000
    still = Run("still", np.arange(n) * 1e-3, np.full(n, 0.01), np.full(n, 0.5))
    with pytest.raises(RunsTooShortError, match=r"longer runs, or a shorter block_s\)") as refused:
        diagnose(TRUTH, [still])
    assert "--" not in str(refused.value) and refused.value.shorter == ("block_s",)
