"""`cellctl bench kin|servo|diagnose`: their numbers are checked by argparse or before the
benchmark, naming the option, as `bench bus` checked its own (found by an exploratory review:
IndexError, ZeroDivisionError and 'negative dimensions' tracebacks)."""

from __future__ import annotations

from typing import Any

import pytest

from cellctl.bench import diagnose as diagnose_bench
from cellctl.bench import kin as kin_bench
from cellctl.bench import servo as servo_bench
from cellctl.cli import main
from cellctl.errors import ConfigError


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    def started(*_args: Any, **_kwargs: Any) -> None:
        raise AssertionError("the benchmark started")

    for module in (kin_bench, servo_bench, diagnose_bench):
        monkeypatch.setattr(module, "run", started)
    monkeypatch.setattr(diagnose_bench, "sweep_threshold", started)


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["kin", "--batch", "0"], "--batch"),
        (["kin", "--batch", "-5"], "--batch"),
        (["kin", "--calls", "0"], "--calls"),
        (["kin", "--dls-targets", "-3"], "--dls-targets"),
        (["servo", "--rate", "0"], "--rate"),
        (["servo", "--rate", "nan"], "--rate"),
        (["servo", "--seconds", "-1"], "--seconds"),
        (["servo", "--seconds", "nan"], "--seconds"),
        (["diagnose", "--seconds", "0"], "--seconds"),
        (["diagnose", "--seconds", "nan"], "--seconds"),
        (["diagnose", "--sindy-threshold", "nan"], "--sindy-threshold"),
        (["diagnose", "--cases", ""], "--cases"),  # had run all 14 cases
        (["diagnose", "--cases", "viscous,viscous"], "--cases"),
    ],
)
def test_a_nonsense_bench_argument_is_refused_by_its_option(
    capsys: pytest.CaptureFixture[str], no_work: None, argv: list[str], option: str
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["bench", *argv])
    assert exit_.value.code == 2
    assert f"argument {option}" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["servo", "--seconds", "1e9"], "servo ticks, above the limit of 2e+07"),
        (["servo", "--seconds", "0.0001"], "is 1 servo ticks; the timing needs at least 10"),
        (["diagnose", "--cases", "viscous", "--seconds", "0.5"], "runs of at least 4 s"),
    ],
)
def test_a_bench_run_that_cannot_be_measured_is_refused_before_it_starts(
    capsys: pytest.CaptureFixture[str], no_work: None, argv: list[str], message: str
) -> None:
    assert main(["bench", *argv]) == 2
    assert message in capsys.readouterr().err


def test_bench_diagnose_does_not_advise_an_option_it_lacks(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The diagnosis's own advice ('a shorter --block') is model diagnose's; bench diagnose
    says what it has instead."""

    def too_short(*_args: Any, **_kwargs: Any) -> None:
        raise ConfigError("runs viscous: … (longer runs, or a shorter --block)")

    monkeypatch.setattr(diagnose_bench, "run", too_short)
    assert main(["bench", "diagnose", "--cases", "viscous", "--seconds", "5"]) == 2
    assert "bench diagnose has no --block or --window" in capsys.readouterr().err
