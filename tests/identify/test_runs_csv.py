"""Measured runs in the interchange form (shared/plant-model.md, "Measured runs"): reading,
writing, and errors that name the file and the line (and the column, where there is one)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from cellctl.cli import main
from cellctl.effects import AxisModel, Viscous
from cellctl.errors import ConfigError
from cellctl.identify.runs import Run, load_run, save_run

DT = 1e-3  # [s]


def _rows(n: int = 20, dt: float = DT) -> list[list[str]]:
    """n rows of t, u, q as strings, t = k·dt."""
    return [[f"{k * dt:.6f}", f"{0.1 * k:.6g}", f"{0.01 * k:.6g}"] for k in range(n)]


def _write(
    path: Path, rows: list[list[str]], header: str = "t,u,q", preamble: str = "# bench\n"
) -> Path:
    path.write_text(preamble + header + "\n" + "\n".join(",".join(r) for r in rows) + "\n")
    return path


# ---- what a run file may hold ----------------------------------------------------------------


def test_comments_blank_lines_and_extra_columns_are_accepted(tmp_path: Path) -> None:
    path = tmp_path / "bench.csv"
    rows = [
        [f"{k * DT:.3f}", f"{k}", "extra", f"{0.5 * k}", f"{-k}"] for k in range(12)
    ]  # t, position, a text column, input, another number
    preamble = "# recorded on the tilt bench\n#  columns: t, pos, note, cmd, current\n\n"
    _write(path, rows, header="t, pos ,note,cmd,current", preamble=preamble)
    run = load_run(path, "cmd", "pos")
    assert run.name == "bench" and len(run) == 12
    np.testing.assert_allclose(run.t, np.arange(12) * DT, rtol=0, atol=1e-12)
    assert np.array_equal(run.u, 0.5 * np.arange(12))
    assert np.array_equal(run.q, np.arange(12.0))
    assert run.dt == pytest.approx(DT)


def test_columns_may_come_in_any_order_and_lines_end_in_crlf(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    lines = ["# comment", "q,u,t"] + [f"{2 * k},{3 * k},{k * DT:.3f}" for k in range(10)]
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode())
    run = load_run(path, "u", "q")
    assert np.array_equal(run.q, 2.0 * np.arange(10)) and np.array_equal(run.u, 3.0 * np.arange(10))


def test_a_saved_run_reads_back(tmp_path: Path) -> None:
    t = np.arange(5000) * DT
    quantum = 2 * math.pi / 40_000
    run = Run("bench", t, np.sin(3 * t) + 1e-7 * t, np.floor(np.cos(2 * t) / quantum) * quantum)
    path = tmp_path / "bench.csv"
    save_run(run, path, "volts", "angle", comment="first line\nsecond line")
    text = path.read_text(encoding="utf-8").splitlines()
    assert text[:3] == ["# first line", "# second line", "t,volts,angle"]
    back = load_run(path, "volts", "angle")
    assert back.name == "bench" and len(back) == len(run)
    np.testing.assert_allclose(back.t, run.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.u, run.u, rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(back.q, run.q, rtol=1e-11, atol=1e-15)


def test_the_emps_runs_read_with_their_extra_columns() -> None:
    emps = Path("/work/shared/data/emps")
    if not emps.is_dir():
        pytest.skip(f"no EMPS data at {emps}")
    for name in ("emps.csv", "emps_pulses.csv"):  # t, force, q, vir, qg (, pulse_v)
        run = load_run(emps / name, "force", "q")
        assert len(run) == 24841 and run.dt == pytest.approx(1e-3), name
        assert np.all(np.isfinite(run.u)) and np.all(np.isfinite(run.q))


def test_a_slice_keeps_the_rate() -> None:
    t = np.arange(100) * DT
    run = Run("r", t, t, t)
    part = run.slice(10, 30)
    assert len(part) == 20 and part.t[0] == t[10] and part.dt == pytest.approx(DT)


# ---- malformed files: ConfigError naming the file, the line, the column ---------------------


def _error(path: Path, input_column: str = "u", coordinate_column: str = "q") -> str:
    with pytest.raises(ConfigError) as info:
        load_run(path, input_column, coordinate_column)
    message = str(info.value)
    assert message.startswith(f"{path}"), message
    return message


def _line(message: str) -> int:
    found = re.match(r"^.*?\.csv:(\d+):", message)
    assert found, f"no line number in {message!r}"
    return int(found.group(1))


def test_a_missing_column_is_named_with_the_header_line(tmp_path: Path) -> None:
    path = _write(tmp_path / "r.csv", _rows(), header="t,u,position")
    message = _error(path)
    assert _line(message) == 2  # the header, after one comment line
    assert "'q'" in message and "coordinate" in message and "position" in message


def test_a_column_named_twice_is_refused(tmp_path: Path) -> None:
    """Before, the first of the two was used without a word."""
    rows = [[*r, "0.5"] for r in _rows()]
    path = _write(tmp_path / "r.csv", rows, header="t,u,q,q")
    message = _error(path)
    assert _line(message) == 2 and "names q twice" in message


def test_a_missing_time_column_is_named(tmp_path: Path) -> None:
    path = _write(tmp_path / "r.csv", _rows(), header="time,u,q")
    message = _error(path)
    assert _line(message) == 2 and "'t'" in message


@pytest.mark.parametrize(
    ("column", "cell", "what"),
    [
        (0, "0.00x", "is not a number"),
        (1, "", "is not a number"),
        (2, "one", "is not a number"),
        (1, "nan", "is not finite"),
        (2, "inf", "is not finite"),
    ],
)
def test_a_bad_cell_names_its_line_and_column(
    tmp_path: Path, column: int, cell: str, what: str
) -> None:
    rows = _rows()
    rows[7][column] = cell
    path = _write(tmp_path / "r.csv", rows)
    message = _error(path)
    assert _line(message) == 10  # comment, header, then rows 0..7
    assert f"column {'tuq'[column]!r}" in message and what in message


def test_a_cell_in_an_ignored_column_is_not_read(tmp_path: Path) -> None:
    rows = [[*r, "n/a"] for r in _rows()]
    path = _write(tmp_path / "r.csv", rows, header="t,u,q,note")
    assert len(load_run(path, "u", "q")) == 20


def test_a_row_with_the_wrong_field_count_is_named(tmp_path: Path) -> None:
    rows = _rows()
    rows[4] = rows[4][:2]
    path = _write(tmp_path / "r.csv", rows)
    message = _error(path)
    assert _line(message) == 7 and "2 fields" in message and "3" in message


@pytest.mark.parametrize("t_bad", ["0.004000", "0.003000"])  # repeats, goes back
def test_a_time_that_does_not_increase_is_named(tmp_path: Path, t_bad: str) -> None:
    rows = _rows()
    rows[5][0] = t_bad  # row 5 follows t = 0.004
    path = _write(tmp_path / "r.csv", rows)
    message = _error(path)
    assert _line(message) == 8, message  # comment, header, rows 0..5: the row that fails
    assert "'t'" in message and "does not increase" in message


def test_a_time_that_does_not_increase_is_named_after_a_blank_line(tmp_path: Path) -> None:
    """Blank lines between the rows are skipped; the line number is still the file's line.

    (The field-count and cell errors count lines so; the time checks count rows.)
    """
    rows = _rows()
    rows[5][0] = rows[4][0]
    lines = ["# bench", "t,u,q"] + [",".join(r) for r in rows]
    lines.insert(2 + 3, "")  # a blank line before row 3
    path = tmp_path / "r.csv"
    path.write_text("\n".join(lines) + "\n")
    assert lines[_line(_error(path)) - 1] == ",".join(rows[5])


def test_a_rate_that_is_not_fixed_is_named(tmp_path: Path) -> None:
    rows = _rows(30)
    rows[12][0] = f"{12 * DT + 0.2 * DT:.6f}"  # one late sample
    path = _write(tmp_path / "r.csv", rows)
    message = _error(path)
    assert _line(message) == 2 + 12 + 1, message  # the late sample's line
    assert "not a fixed rate" in message


def test_a_rate_that_is_not_fixed_is_named_after_a_blank_line(tmp_path: Path) -> None:
    rows = _rows(30)
    rows[12][0] = f"{12 * DT + 0.2 * DT:.6f}"
    lines = ["# bench", "t,u,q"] + [",".join(r) for r in rows]
    lines.insert(2 + 6, "")  # a blank line before row 6
    path = tmp_path / "r.csv"
    path.write_text("\n".join(lines) + "\n")
    assert lines[_line(_error(path)) - 1] == ",".join(rows[12])


def test_a_jitter_within_the_tolerance_is_a_fixed_rate(tmp_path: Path) -> None:
    rows = _rows(30)
    rows[12][0] = f"{12 * DT + 2e-4 * DT:.9f}"  # 0.02 % of a step
    assert len(load_run(_write(tmp_path / "r.csv", rows), "u", "q")) == 30


@pytest.mark.parametrize("n", [0, 1, 9])
def test_too_few_rows_are_refused(tmp_path: Path, n: int) -> None:
    message = _error(_write(tmp_path / "r.csv", _rows(n)))
    assert f"{n} samples" in message and "at least 10" in message


def test_ten_rows_are_enough(tmp_path: Path) -> None:
    assert len(load_run(_write(tmp_path / "r.csv", _rows(10)), "u", "q")) == 10


def test_a_file_of_only_comments_has_no_header(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    path.write_text("# nothing\n\n# here\n")
    assert "no header" in _error(path)


def test_a_missing_file_is_named(tmp_path: Path) -> None:
    assert "cannot read" in _error(tmp_path / "absent.csv")


# ---- the command on unusable runs: a clear error, not a traceback --------------------------

MODEL = AxisModel("m", "u", "q", inertia=0.01, gain=1.0, effects=(Viscous(b=0.02),))


def _diagnose_cli(tmp_path: Path, *runs: Path) -> int:
    """The command's exit code; an exception escaping it fails the test with its message."""
    model = tmp_path / "m.toml"
    MODEL.save(model)
    argv = ["model", "diagnose", str(model), *map(str, runs), "--json", str(tmp_path / "r.json")]
    try:
        return main(argv)
    except Exception as exc:
        pytest.fail(f"the command raised {type(exc).__name__}: {exc} (expected exit 2)")


def test_the_command_names_a_malformed_run_and_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rows = _rows()
    rows[7][2] = "x"
    path = _write(tmp_path / "bad.csv", rows)
    code = _diagnose_cli(tmp_path, path)
    err = capsys.readouterr().err
    assert code == 2 and f"{path}:10" in err and "'q'" in err


def _sine_run(path: Path, seconds: float, dt: float) -> Path:
    t = np.arange(0.0, seconds, dt)
    save_run(Run(path.stem, t, np.sin(t), np.round(np.sin(t), 4)), path, "u", "q")
    return path


def test_the_command_refuses_runs_at_different_rates_with_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two valid files, 1 kHz and 500 Hz: the workflow needs one rate; the command must say so
    (exit 2, `cellctl: ...` naming the run), not end in a traceback."""
    a = _sine_run(tmp_path / "a.csv", 5.0, 1e-3)
    b = _sine_run(tmp_path / "b.csv", 5.0, 2e-3)
    code = _diagnose_cli(tmp_path, a, b)
    err = capsys.readouterr().err
    assert code == 2 and "b" in err and "500" in err


def test_the_command_refuses_a_run_too_short_to_diagnose_with_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A valid 50-sample file (load_run accepts ≥ 10) holds no 0.2 s shooting window."""
    short = _sine_run(tmp_path / "short.csv", 0.05, 1e-3)
    code = _diagnose_cli(tmp_path, short)
    err = capsys.readouterr().err
    assert code == 2 and "window" in err
