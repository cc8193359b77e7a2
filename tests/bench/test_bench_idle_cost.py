"""`cellctl bench idle-cost`: a short run; no timing is asserted, only that every condition's
row and ratios come out as sane numbers, and that the busy wait waits as long as asked."""

from __future__ import annotations

import time

import pytest

from cellctl.bench import idle_cost as bench
from cellctl.cli import main


def test_bench_idle_cost_prints_every_condition(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "idle-cost", "--samples", "10"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "10 samples per condition" in lines[0], lines[0]
    names = [bench.BACK_TO_BACK]
    for gap in bench.GAPS:
        names += [f"asleep {gap * 1e3:g} ms", f"busy in C {gap * 1e3:g} ms"]
    assert [line.split("  ")[0] for line in lines[2:]] == names
    for line, name in zip(lines[2:], names, strict=True):
        p50, p90, p99, r50, r99 = line[len(name) :].split()
        assert 0.0 < float(p50) <= float(p90) <= float(p99) < 1e5, line  # µs
        assert r50.endswith("×") and r99.endswith("×"), line
    assert lines[2].split()[-2:] == ["1.00×", "1.00×"]  # back to back is its own baseline


def test_the_busy_wait_waits_at_least_as_long_as_asked() -> None:
    start = time.perf_counter()
    bench.busy_wait_in_c(0.02)
    assert 0.02 <= time.perf_counter() - start < 0.5  # a stall of the machine may lengthen it


def test_bench_idle_cost_refuses_too_few_samples(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "idle-cost", "--samples", "3"]) == 2
    assert "at least 10" in capsys.readouterr().out
