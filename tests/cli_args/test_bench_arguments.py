"""`cellctl bench kin|servo|diagnose`: their numbers are checked by argparse or before the
benchmark, naming the option, as `bench bus` checked its own (found by an exploratory review:
IndexError, ZeroDivisionError and 'negative dimensions' tracebacks)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from cellctl.bench import diagnose as diagnose_bench
from cellctl.bench import kin as kin_bench
from cellctl.bench import servo as servo_bench
from cellctl.cli import main
from cellctl.effects import AxisModel, Viscous
from cellctl.errors import ConfigError
from cellctl.identify.diagnose import diagnose
from cellctl.identify.runs import Run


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
    """The diagnosis's own refusal of runs too short for its blocks: model diagnose advises
    --block, which bench diagnose lacks (it printed that advice beside a suffix saying so);
    bench diagnose advises its --seconds alone."""

    def too_short(*_args: Any, **_kwargs: Any) -> None:
        n = 6000  # 6 s at 1 kHz of an axis that never moves: no motion in the fit blocks
        still = Run("viscous", np.arange(n) * 1e-3, np.full(n, 0.01), np.full(n, 0.5))
        diagnose(AxisModel("rig", "u", "q", 0.01, 1.0, (Viscous(b=0.02),)), [still])

    monkeypatch.setattr(diagnose_bench, "run", too_short)
    assert main(["bench", "diagnose", "--cases", "viscous", "--seconds", "6"]) == 2
    err = capsys.readouterr().err
    assert "samples of motion in the fit blocks" in err and "--seconds, now 6" in err, err
    assert "--block" not in err and "--window" not in err, err


def test_bench_diagnose_passes_other_refusals_on_unchanged(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A refusal that no run length mends (a runaway loop) gets no advice about --seconds."""

    def runaway(*_args: Any, **_kwargs: Any) -> None:
        raise ConfigError("run sine_00: its input grows … a loop that runs away")

    monkeypatch.setattr(diagnose_bench, "run", runaway)
    assert main(["bench", "diagnose", "--cases", "viscous", "--seconds", "5"]) == 2
    err = capsys.readouterr().err
    assert "runs away" in err and "--seconds" not in err, err
