"""`cellctl bench bus`: a short run with a real robot process; no timing is asserted, only that
every row, ratio and the jitter come out as sane numbers."""

from __future__ import annotations

import math
import re

import pytest

from cellctl.bench import bus as bench
from cellctl.cli import main


def test_bench_bus_prints_rows_ratios_and_jitter(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["bench", "bus", "--seconds", "1", "--rate", "300", "--servo-seconds", "0.5"])
    out = capsys.readouterr().out
    assert code == 0, out
    lines = out.splitlines()
    assert re.search(r"(\d+)/(\d+) of 300 samples unanswered", lines[0]), lines[0]
    for name in bench.ROWS:
        row = next(x for x in lines if x.startswith(name))
        p50, p90, p99, n, *ratios = row[len(name) :].split()
        assert 0.0 < float(p50) <= float(p90) <= float(p99) < 1e6, row  # µs, under a second
        assert 100 <= int(n) <= 300, row  # the warm-up dropped, nearly all answered
        assert len(ratios) == (2 if name in bench.BASELINES else 0), row
        for ratio in ratios:
            assert ratio.endswith("×") and 0.0 < float(ratio[:-1]) < 1e3, row
    ratio_line = next(x for x in lines if x.startswith("ratio cellctl / raw round trip"))
    ratios = [float(x) for x in re.findall(r"p(?:50|99) ([\d.]+)×", ratio_line)]
    assert len(ratios) == 4 and all(math.isfinite(r) and r > 0.0 for r in ratios), ratio_line
    jitter = next(x for x in lines if x.startswith("servo loop at 1,000 Hz"))
    assert all(f"{p} " in jitter for p in ("p50", "p90", "p99", "max")), jitter


def test_the_raw_leg_carries_the_sizes_of_the_real_messages() -> None:
    from cellctl.bus import encode
    from cellctl.robots import load_arm

    out, back = bench.payload_sizes(load_arm(bench.ROBOT))
    assert out == len(encode(bench.tracker_sample(1234.56789)))
    assert 140 < back < 200  # a stamp and five joint angles at full float precision
