"""`cellctl bench idle-cost`: the robot's per-sample work after the process sat idle.

In `cellctl bench bus` the robot's Python costs two to five times what the same calls cost
back to back (docs/bus-latency.md). This bench runs that work in one process, with no bus: the
pose payload decoded, the estimator updated, X_BP̂ and the IK solved, the setpoint encoded
(`bus.SampleWork`, the bus bench's own). It runs back to back, and after an idle gap before
each sample, spent either asleep or busy in C. The C loop, `sum(itertools.repeat(0, n))` in
chunks of ≈ 10 µs, runs almost no Python and touches almost no memory. So it tells apart the
two usual suspects:

- the CPU parked while asleep (a halted virtual CPU, a low clock), which a busy wait avoids;
- the caches and branch predictors emptied by whatever else the machine ran meanwhile, which
  grows with the gap however the process waits.

The conditions take turns in blocks of a few samples, so a burst of load falls on all of them
alike. Sample stamps advance at 300 Hz whatever the gap, so the estimator takes the same
branches in every condition.
"""

from __future__ import annotations

import functools
import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cellctl.bench.bus import ROBOT, SampleWork, tracker_sample
from cellctl.bus import PoseSample, decode, encode
from cellctl.geometry import Array
from cellctl.robots import load_arm

GAPS = (0.2e-3, 1e-3, 3.3e-3, 10e-3)  # [s] idle before each sample
SAMPLE_PERIOD = 1.0 / 300.0  # [s] between the stamps of successive samples, as `bench bus`
BLOCK = 10  # samples per condition before the next takes its turn
WARMUP_SAMPLES = 50  # dropped: the estimator settling
BACK_TO_BACK = "back to back"
BUSY_CHUNK = 2000  # additions per chunk of the busy wait, ≈ 10 µs here


@dataclass(frozen=True)
class IdleCostReport:
    conditions: list[str]
    costs: list[Array]  # (k,) [s] per condition: the work's duration, sample by sample
    samples: int  # per condition

    def table(self) -> str:
        base = self.costs[self.conditions.index(BACK_TO_BACK)]
        lines = [f"{'':<26} {'p50 µs':>8} {'p90 µs':>8} {'p99 µs':>8}   ×b2b p50  ×b2b p99"]
        for name, c in zip(self.conditions, self.costs, strict=True):
            p50, p90, p99 = np.percentile(c, [50, 90, 99]) * 1e6
            r50 = p50 / (np.percentile(base, 50) * 1e6)
            r99 = p99 / (np.percentile(base, 99) * 1e6)
            lines.append(
                f"{name:<26} {p50:>8.1f} {p90:>8.1f} {p99:>8.1f}   {r50:7.2f}×  {r99:7.2f}×"
            )
        return "\n".join(lines)


def busy_wait_in_c(seconds: float) -> None:
    """Keep the CPU busy for `seconds` in C: chunks of ≈ 10 µs of `sum` over a repeat, the
    clock checked between them (a few bytecodes, the only Python run meanwhile)."""
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        sum(itertools.repeat(0, BUSY_CHUNK))


def run(samples: int = 300, gaps: tuple[float, ...] = GAPS) -> IdleCostReport:
    """`samples` timed samples per condition (back to back, then asleep and busy per gap)."""
    work = SampleWork(load_arm(ROBOT))
    waits: list[tuple[str, Callable[[], None]]] = [(BACK_TO_BACK, lambda: None)]
    for gap in gaps:
        waits.append((f"asleep {gap * 1e3:g} ms", functools.partial(time.sleep, gap)))
        waits.append((f"busy in C {gap * 1e3:g} ms", functools.partial(busy_wait_in_c, gap)))
    clock = time.perf_counter
    stamps = itertools.count()
    costs: list[list[float]] = [[] for _ in waits]

    def one_sample() -> float:
        stamp = next(stamps) * SAMPLE_PERIOD
        payload = encode(tracker_sample(stamp))
        start = clock()
        sample = decode(PoseSample, payload)
        work.estimate(sample)
        work.reply(stamp, work.solve(stamp + 0.5e-3))
        return clock() - start

    for _ in range(WARMUP_SAMPLES):
        one_sample()
    rounds = -(-samples // BLOCK)
    for r in range(rounds):
        for i in range(len(waits)):  # each round starts with the next condition
            k = (i + r) % len(waits)
            wait = waits[k][1]
            for _ in range(BLOCK):
                wait()
                costs[k].append(one_sample())
    return IdleCostReport(
        [name for name, _ in waits],
        [np.asarray(c[:samples], dtype=float) for c in costs],
        samples,
    )
