"""`study`, `demo` and `robot urdf`: an output that cannot be written is refused before the work,
a figure that fails never costs the report or the JSON, and the demos' numbers are checked by
argparse or before the run, naming the option (found by an exploratory review)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

import cellctl.study.friction_study
import cellctl.study.plot
from cellctl.cli import demo, main
from cellctl.cli.outputs import check_output
from cellctl.errors import ConfigError


def _started(*_args: Any, **_kwargs: Any) -> None:
    raise AssertionError("the work started")


def _cannot_draw(*_args: Any, **_kwargs: Any) -> None:
    raise OSError(5, "Input/output error")


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """The study and the demos fail the test if they start."""
    monkeypatch.setattr(cellctl.study.friction_study, "run_study", _started)
    monkeypatch.setattr(demo, "run_ellipse", _started)
    monkeypatch.setattr(demo, "run_fixtureless", _started)


STUDY = ["study", "friction-compensation", "--quiet", "--quick"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        # the study ran 11 s, then NotADirectoryError / IsADirectoryError
        ([*STUDY, "--report", "{tmp}/afile/r.json"], "--report {tmp}/afile/r.json: "),
        ([*STUDY, "--report", "{tmp}"], "--report {tmp}: is a directory"),
        ([*STUDY, "--report", "{tmp}/r.json", "--plot", "{tmp}/afile/p.png"], "--plot "),
        ([*STUDY, "--report", "{tmp}/r.json", "--plot", "{tmp}/p.jpgg"], "cannot write '.jpgg'"),
        # the ellipse ran 8 s, then FileNotFoundError
        (["demo", "ellipse", "--json", "{tmp}/afile/x.json"], "--json {tmp}/afile/x.json: "),
        (["demo", "ellipse", "--plot", "{tmp}"], "--plot {tmp}: is a directory"),
        (["demo", "ellipse", "--plot", "{tmp}/p.pngg"], "cannot write '.pngg'"),
        (["demo", "fixtureless", "--json", "{tmp}/afile/f.json"], "--json {tmp}/afile/f.json"),
        # and the numbers the run would have failed on, or hung on
        (["demo", "ellipse", "--laps", "1e6"], "= 4e+09 servo ticks, above the limit"),
        (["demo", "ellipse", "--laps", "0.001"], "--laps 0.001 is 4 setpoints at 1000 Hz"),
        (["demo", "ellipse", "--setpoint-rate", "300"], "--setpoint-rate 300 Hz must divide"),
        (["demo", "fixtureless", "--laps", "1e5"], "servo ticks, above the limit"),
    ],
)
def test_the_commands_refuse_before_any_work(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    no_work: None,
    argv: list[str],
    message: str,
) -> None:
    (tmp_path / "afile").touch()
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    assert message.replace("{tmp}", str(tmp_path)) in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["ellipse", "--laps", "0"], "--laps"),  # IndexError
        (["ellipse", "--laps", "-1"], "--laps"),  # negative dimensions
        (["ellipse", "--laps", "nan"], "--laps"),
        (["ellipse", "--laps", "inf"], "--laps"),
        (["ellipse", "--rate", "0"], "--rate"),  # ZeroDivisionError
        (["ellipse", "--rate", "-100"], "--rate"),
        (["ellipse", "--rate", "nan"], "--rate"),
        (["ellipse", "--setpoint-rate", "0"], "--setpoint-rate"),  # had meant "same as --rate"
        (["fixtureless", "--laps", "0"], "--laps"),
        (["fixtureless", "--speed", "nan"], "--speed"),
        (["fixtureless", "--speed", "inf"], "--speed"),  # math domain error
        (["fixtureless", "--turn", "nan"], "--turn"),
    ],
)
def test_a_nonsense_demo_number_is_refused_by_its_option(
    capsys: pytest.CaptureFixture[str], no_work: None, argv: list[str], option: str
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["demo", *argv])
    assert exit_.value.code == 2
    assert f"argument {option}" in capsys.readouterr().err


def test_a_figure_that_fails_keeps_the_demos_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The plot came first, and its traceback lost the JSON; the JSON's folder is made."""
    monkeypatch.setattr(demo, "plot_run", _cannot_draw)
    out = tmp_path / "new" / "x.json"
    argv = ["demo", "ellipse", "--laps", "0.05", "--json", str(out)]
    argv += ["--plot", str(tmp_path / "p.png")]
    assert main(argv) == 1
    assert json.loads(out.read_text())["laps"] == 0.05
    assert "cellctl: --plot " in capsys.readouterr().err


def test_a_palette_too_fast_for_the_arm_names_the_option(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """ruckig's own words ("DoF 0 will inevitably have reached a velocity …") named no option."""
    assert main(["demo", "fixtureless", "--speed", "10", "--laps", "0.3"]) == 2
    err = capsys.readouterr().err
    assert "cannot follow the palette moving 'line' at --speed 10 m/s" in err, err


REPORT = {
    "tables": {},
    "tuner": {
        "choice": {"amplitude": 1.0, "frequency_hz": 50.0},
        "held_out": {"tuned": {"median_pct": 1.0}, "hand": {"median_pct": 2.0}},
    },
    "map": {
        "effective": {
            key: {"works_range_hz": None, "works_well_range_hz": [1.0, 2.0]}
            for key in ("bench", "ideal_amplifier")
        }
    },
    "seconds": {"total": 1.0},
}


class _Result:
    report = REPORT


def test_a_figure_that_fails_keeps_the_studys_report_and_tables(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The report was written, but the figure's traceback came before the tables were
    printed; and a report in a folder yet to be made was a FileNotFoundError."""
    monkeypatch.setattr(cellctl.study.friction_study, "run_study", lambda *a, **k: _Result())
    monkeypatch.setattr(cellctl.study.plot, "plot_study", _cannot_draw)
    report = tmp_path / "new" / "r.json"
    argv = [*STUDY, "--report", str(report), "--plot", str(tmp_path / "p.png")]
    assert main(argv) == 1
    assert json.loads(report.read_text()) == REPORT
    out, err = capsys.readouterr()
    assert "tuner: 1 N·m at 50 Hz" in out and "study: 1.0 s" in out
    assert "cellctl: --plot " in err and "cannot write the figure" in err


def test_urdf_is_written_in_folders_it_makes(tmp_path: Path) -> None:
    out = tmp_path / "new" / "u.urdf"
    assert main(["robot", "urdf", "crs-a255", "-o", str(out)]) == 0  # FileNotFoundError before
    assert out.read_text().startswith("<?xml")


@pytest.mark.parametrize(
    ("relative", "message"),
    [(".", "is a directory"), ("afile/u.urdf", "is a file, not a folder")],
)
def test_a_urdf_output_that_cannot_be_written_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], relative: str, message: str
) -> None:
    (tmp_path / "afile").touch()
    assert main(["robot", "urdf", "crs-a255", "-o", str(tmp_path / relative)]) == 2
    err = capsys.readouterr().err
    assert f"-o {tmp_path / relative}: " in err and message in err, err


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full here")
def test_a_full_disk_is_a_message_not_a_traceback(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robot", "urdf", "crs-a255", "-o", "/dev/full"]) == 2
    assert "-o /dev/full: cannot write it: No space left on device" in capsys.readouterr().err


def test_only_the_arms_own_refusals_are_blamed_on_the_palettes_speed(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every CellctlError of the run was reworded as "the arm cannot follow the palette …
    (a lower --speed or --turn)"; an error that is not ruckig's or the IK's keeps its words."""
    import cellctl.cli.demo

    def refuses(*_args: object, **_kwargs: object) -> None:
        raise ConfigError("the tracker spec's rate_hz must be > 0")

    monkeypatch.setattr(cellctl.cli.demo, "run_fixtureless", refuses)
    assert main(["demo", "fixtureless", "--laps", "0.3"]) == 2
    err = capsys.readouterr().err
    assert "rate_hz must be > 0" in err and "--speed" not in err, err


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write any file: os.access says yes")
def test_an_existing_file_is_judged_by_its_own_permission(tmp_path: Path) -> None:
    """Before, only the folder was: a read-only file passed, and failed after the work; a
    writable file in a read-only folder (/dev/stdout for a user) was refused."""
    folder = tmp_path / "ro"
    folder.mkdir()
    locked, open_file = folder / "locked.json", folder / "open.json"
    locked.write_text("{}")
    open_file.write_text("{}")
    locked.chmod(0o444)
    folder.chmod(0o555)
    try:
        with pytest.raises(ConfigError, match="the file is not writable"):
            check_output(locked, "--json")
        check_output(open_file, "--json")  # overwritten in place: the folder's mode is no matter
        with pytest.raises(ConfigError, match="is not writable"):
            check_output(folder / "new.json", "--json")
    finally:
        folder.chmod(0o755)
