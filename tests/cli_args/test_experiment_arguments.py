"""`cellctl experiment`: nonsense numbers, outputs that cannot be written and absurd run sizes
are refused before the simulation starts, naming the option (found by an exploratory review:
tracebacks after the whole sweep, and hangs)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from cellctl.cli import experiment, main

ROOT = Path(__file__).resolve().parents[2]
GIVEN = ROOT / "docs" / "data" / "juggler" / "given.toml"
# The juggler's tilt without its torque saturation: a loop that is unstable runs away.
NO_SATURATION = """
name = "tilt"
input = "u"
coordinate = "q"
inertia = 0.0131
gain = 0.12753

[[effect]]
kind = "viscous"
b = 0.0436
"""


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """The experiments fail the test if they start: every refusal below comes before them."""

    def started(*_args: Any, **_kwargs: Any) -> None:
        raise AssertionError("the experiment started")

    for name in ("step_sweep", "sine_excitation", "free_decay"):
        monkeypatch.setattr(experiment, name, started)


def _run(*args: str) -> int:
    """`cellctl experiment EXPERIMENT --model GIVEN ARGS…`, args being EXPERIMENT ARGS…"""
    return main(["experiment", args[0], "--model", str(GIVEN), *args[1:]])


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["step-sweep", "--levels", "-1", "1", "nan"], "--levels"),
        (["step-sweep", "--levels", "-1", "1", "inf"], "--levels"),
        (["step-sweep", "--levels", "inf", "1", "3"], "--levels"),
        (["step-sweep", "--tail", "nan"], "--tail"),
        (["step-sweep", "--tail", "inf"], "--tail"),
        (["step-sweep", "--hold", "0"], "--hold"),
        (["step-sweep", "--kick-time", "-1"], "--kick-time"),
        (["step-sweep", "--dt", "nan"], "--dt"),
        (["step-sweep", "--substeps", "0"], "--substeps"),
        (["free-decay", "--q0", "nan"], "--q0"),
        (["free-decay", "--q0", "inf"], "--q0"),
        (["sine", "--seconds-each", "0"], "--seconds-each"),
        (["sine", "--kp", "10", "--kd", "nan"], "--kd"),
        (["sine", "--bandwidth", "nan"], "--bandwidth"),
        (["sine", "--bandwidth", "-5"], "--bandwidth"),
        (["sine", "--u-max", "nan"], "--u-max"),  # had meant "no limit"
        (["sine", "--u-max", "-1"], "--u-max"),  # had pinned u to −1
        (["sine", "--out-dir", ""], "--out-dir"),  # had written the runs into the cwd
    ],
)
def test_a_nonsense_number_is_refused_by_its_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_work: None, args: list[str], option: str
) -> None:
    with pytest.raises(SystemExit) as exit_:
        _run(*args, "--out-dir", str(tmp_path / "runs"))
    assert exit_.value.code == 2
    assert f"argument {option}" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        # an hour's sweep or a 74 GiB allocation, now refused with the size and the limit
        (["step-sweep", "--hold", "1e7"], "plant steps, above the limit"),
        (["step-sweep", "--kick-time", "1e7"], "plant steps, above the limit"),
        (["step-sweep", "--dt", "1e-9", "--hold", "0.6"], "plant steps, above the limit"),
        (["step-sweep", "--levels", "-1", "1", "1e9"], "1e+09 levels × 4250 samples"),
        (["step-sweep", "--substeps", "100000"], "× 100000 substeps"),
        (["free-decay", "--seconds", "1e8"], "plant steps, above the limit"),
        (["free-decay", "--seconds", "1e300", "--dt", "1e-300"], "inf plant steps"),
        # the experiments' own messages named hold_s and tail_s
        (["step-sweep", "--hold", "0.01"], "--hold 0.01 s is 10 samples of --dt 0.001 s"),
        (["step-sweep", "--tail", "5"], "--tail 5 s is not shorter than --hold 4 s"),
        (["step-sweep", "--tail", "1e-5"], "--tail 1e-05 s is less than one sample"),
        (["sine", "--seconds-each", "0.001"], "--seconds-each 0.001 s is 1 samples"),
        (["free-decay", "--seconds", "0.001"], "--seconds 0.001 s is 1 samples"),
        (["sine", "--kp", "1", "--kd", "1", "--bandwidth", "3"], "the bandwidth or the gains"),
    ],
)
def test_a_run_that_cannot_be_done_is_refused_before_it_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_work: None, args: list[str], message: str
) -> None:
    assert _run(*args, "--out-dir", str(tmp_path / "runs")) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("relative", "message"),
    [("afile", "is a file"), ("afile/sub", "afile is a file, not a folder")],
)
def test_an_out_dir_that_cannot_be_made_is_refused_before_the_sweep(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    no_work: None,
    relative: str,
    message: str,
) -> None:
    """Before, the 34-level sweep ran (12 s) and then os.mkdir raised FileExistsError."""
    (tmp_path / "afile").touch()
    assert _run("step-sweep", "--out-dir", str(tmp_path / relative)) == 2
    err = capsys.readouterr().err
    assert f"cellctl: --out-dir {tmp_path / relative}: " in err and message in err, err


def test_runs_of_an_earlier_sweep_left_in_the_out_dir_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_work: None
) -> None:
    """An 8-level sweep, then a 4-level one into the same folder, left step_04…07 beside the
    new step_00…03, and `model diagnose DIR/step_*.csv` mixed the two."""
    out = tmp_path / "runs"
    out.mkdir()
    for i in range(8):
        (out / f"step_{i:02d}.csv").write_text("t,u,q\n")
    (out / "sine_00.csv").write_text("t,u,q\n")  # another experiment's: not in the way
    assert _run("step-sweep", "--levels", "-1", "1", "4", "--out-dir", str(out)) == 2
    err = capsys.readouterr().err
    assert "holds 4 step run(s)" in err and "step_04.csv" in err, err


def test_runs_the_experiment_will_overwrite_are_no_obstacle(tmp_path: Path) -> None:
    """The same sweep again into its folder overwrites every run it left."""
    names = [f"step_{i:02d}" for i in range(4)]
    for name in names:
        (tmp_path / f"{name}.csv").write_text("t,u,q\n")
    experiment._check_out_dir(tmp_path, "step", names)


def test_an_unstable_loop_is_reported_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A bandwidth far above the sample rate's diverged to NaN, and the encoder's floor raised
    `ValueError: cannot convert float NaN to integer`; the experiment now names the option."""
    model = tmp_path / "tilt.toml"
    model.write_text(NO_SATURATION)
    argv = ["experiment", "sine", "--model", str(model), "--out-dir", str(tmp_path / "runs")]
    argv += ["--bandwidth", "1e4", "--frequencies", "5", "--seconds-each", "0.5"]
    assert main(argv) == 2
    assert "--bandwidth" in capsys.readouterr().err


def test_the_sine_fit_recovers_the_saturated_axis_it_simulated(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The juggler's axis clips its torque: the fit took only the gain and printed an inertia
    121 % high (0.029 for 0.0131), exit 0. It now takes what reaches the axis."""
    argv = ["sine", "--out-dir", str(tmp_path), "--frequencies", "1", "5", "--seconds-each", "4"]
    assert _run(*argv) == 0
    fitted = capsys.readouterr().out.split("fitted: inertia ")[1]
    assert float(fitted.split(",")[0]) == pytest.approx(0.0131, rel=0.02)
