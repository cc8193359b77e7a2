"""`cellctl bench kin|servo|diagnose|bus|idle-cost`: benchmarks printing medians, percentiles,
ratios."""

from __future__ import annotations

import argparse
from typing import Any

from cellctl.bench import bus as bus_bench
from cellctl.bench import diagnose as diagnose_bench
from cellctl.bench import idle_cost as idle_cost_bench
from cellctl.bench import kin as kin_bench
from cellctl.bench import servo as servo_bench
from cellctl.bench import sindy_baseline
from cellctl.cli.arguments import (
    MAX_SERVO_TICKS,
    check_budget,
    nonnegative_float,
    positive_float,
    positive_int,
)
from cellctl.errors import ConfigError
from cellctl.identify.diagnose import RunsTooShortError
from cellctl.robots import load_arm

MIN_SERVO_TICKS = 10  # a median and percentiles of the tick need a few
# The diagnosis cuts a run into 1 s blocks of three roles (fit, select, test) and trims the
# derivative windows at its ends: 2-3 s runs fail with "no complete shooting window fits in a
# test block", 4 s runs are diagnosed.
MIN_DIAGNOSE_SECONDS = 4.0  # [s]


def register(sub: Any) -> None:
    p = sub.add_parser("bench", help="benchmarks")
    bsub = p.add_subparsers(dest="bench_command", required=True, metavar="WHAT")
    k = bsub.add_parser(
        "kin", help="FK, Jacobian and IK: per call, batched, against pinocchio and DLS IK"
    )
    k.add_argument("--robot", default="crs-a255")
    k.add_argument("--batch", type=positive_int, default=100_000, help="targets per batched call")
    k.add_argument("--calls", type=positive_int, default=3000, help="timed single calls per row")
    k.add_argument(
        "--dls-targets",
        type=positive_int,
        default=300,
        help="targets for the numerical IK baseline",
    )
    k.set_defaults(run=_kin)
    s = bsub.add_parser("servo", help="one servo tick (encoders, PD, ABA step) on the ellipse task")
    s.add_argument("--robot", default="crs-a255")
    s.add_argument("--rate", type=positive_float, default=10_000.0, help="servo rate [Hz]")
    s.add_argument("--seconds", type=positive_float, default=2.0, help="simulated time [s]")
    s.set_defaults(run=_servo)
    d = bsub.add_parser(
        "diagnose",
        help="the discrepancy workflow against a SINDy sparse-regression baseline, same runs",
    )
    d.add_argument(
        "--cases",
        type=_cases,
        default=None,
        help=f"comma-separated cases (default: all of {', '.join(diagnose_bench.CASES)})",
    )
    d.add_argument(
        "--seconds",
        type=positive_float,
        default=30.0,
        help=f"simulated length of each run [s], at least {MIN_DIAGNOSE_SECONDS:g}",
    )
    d.add_argument(
        "--sindy-threshold",
        type=nonnegative_float,
        default=None,
        help="STLSQ threshold of the baseline (default: the one the sweep chose)",
    )
    d.add_argument(
        "--sweep",
        action="store_true",
        help="only re-run the baseline's threshold sweep (on --cases, default its own cases)",
    )
    d.set_defaults(run=_diagnose)
    b = bsub.add_parser(
        "bus",
        help="tracker sample → robot setpoint latency over Zenoh against raw Zenoh; servo jitter",
    )
    b.add_argument(
        "--seconds", type=float, default=4.0, help="[s] of samples, both legs interleaved"
    )
    b.add_argument("--rate", type=float, default=300.0, help="[Hz] tracker sample rate, per leg")
    b.add_argument("--servo-seconds", type=float, default=3.0, help="[s] of the 1 kHz servo loop")
    b.set_defaults(run=_bus)
    w = bsub.add_parser(
        "idle-cost",
        help="the robot's per-sample work back to back and after idle gaps (asleep, busy in C)",
    )
    w.add_argument("--samples", type=int, default=300, help="timed samples per condition")
    w.set_defaults(run=_idle_cost)


def _cases(text: str) -> list[str]:
    """Comma-separated case names, each once (an empty list had silently meant every case)."""
    cases = [c.strip() for c in text.split(",") if c.strip()]
    if not cases:
        raise argparse.ArgumentTypeError(f"{text!r} names no case (leave --cases out for all)")
    repeated = sorted({c for c in cases if cases.count(c) > 1})
    if repeated:
        raise argparse.ArgumentTypeError(f"{', '.join(repeated)} given more than once")
    return cases


def _kin(args: argparse.Namespace) -> int:
    arm = load_arm(args.robot)
    report = kin_bench.run(arm, batch=args.batch, calls=args.calls, dls_targets=args.dls_targets)
    print(f"cellctl bench kin — {arm.name}, random configurations within limits")
    print(report.table())
    print(
        f"DLS baseline: {report.dls_converged:.0%} converged (median {report.dls_iterations:.0f} "
        f"iterations), {report.dls_found_generator:.0%} found the generating branch; the analytic "
        "IK returns every branch"
    )
    return 0


def _servo(args: argparse.Namespace) -> int:
    ticks = args.seconds * args.rate
    check_budget(
        ticks,
        MAX_SERVO_TICKS,
        "servo ticks",
        f"--seconds {args.seconds:g} × --rate {args.rate:g} Hz",
        "a shorter --seconds or a lower --rate",
    )
    if int(ticks) < MIN_SERVO_TICKS:
        raise ConfigError(
            f"--seconds {args.seconds:g} at --rate {args.rate:g} Hz is {int(ticks)} servo ticks; "
            f"the timing needs at least {MIN_SERVO_TICKS}"
        )
    arm = load_arm(args.robot)
    report = servo_bench.run(arm, rate_hz=args.rate, seconds=args.seconds)
    print(f"cellctl bench servo — {arm.name} at {args.rate:,.0f} Hz, seed ellipse, friction on")
    print(report.table())
    print(
        f"real-time factor of the servo tick alone: {report.real_time_factor:.2f}× "
        f"(the tick's median against its period {1e6 / args.rate:.0f} µs)"
    )
    return 0


def _diagnose(args: argparse.Namespace) -> int:
    try:
        cases = diagnose_bench.select(args.cases)
    except ValueError as exc:
        print(f"cellctl bench diagnose: {exc}")
        return 2
    names = [c.name for c in cases]
    if args.seconds < MIN_DIAGNOSE_SECONDS:
        raise ConfigError(
            f"--seconds {args.seconds:g}: the diagnosis needs runs of at least "
            f"{MIN_DIAGNOSE_SECONDS:g} s (its fit, select and test blocks are 1 s each)"
        )
    try:
        return _diagnose_cases(args, names)
    except RunsTooShortError as short:  # its blocks and windows are fixed: only --seconds helps
        raise short.with_remedy(
            f"longer runs: --seconds, now {args.seconds:g}; bench diagnose's blocks are fixed"
        ) from None


def _diagnose_cases(args: argparse.Namespace, names: list[str]) -> int:
    if args.sweep:
        chosen = names if args.cases else list(diagnose_bench.SWEEP_CASES)
        sweep = diagnose_bench.sweep_threshold(chosen, seconds=args.seconds)
        print(f"SINDy threshold sweep on {', '.join(chosen)} ({args.seconds:g} s runs)")
        for th, hits in sweep.items():
            print(f"threshold {th:<6g} {len(hits)}/{len(chosen)}  {', '.join(hits)}")
        return 0
    threshold = sindy_baseline.THRESHOLD if args.sindy_threshold is None else args.sindy_threshold
    report = diagnose_bench.run(names, seconds=args.seconds, threshold=threshold)
    print(
        f"cellctl bench diagnose — {len(names)} cases, one closed-loop quantized run of "
        f"{args.seconds:g} s each, both methods on the same run"
    )
    print(report.table())
    print(report.summary())
    return 0


def _bus(args: argparse.Namespace) -> int:
    if not (args.rate > 0.0 and args.seconds > 0.0 and args.servo_seconds > 0.0):
        print("cellctl bench bus: --rate, --seconds and --servo-seconds must be positive")
        return 2
    report = bus_bench.run(
        rate_hz=args.rate, seconds=args.seconds, servo_seconds=args.servo_seconds
    )
    out, back = report.sizes
    print(
        f"cellctl bench bus — tracker and robot as two processes on tcp/127.0.0.1 (peer, "
        f"scouting off), {args.rate:g} Hz per leg for {args.seconds:g} s, the cellctl and raw "
        f"legs interleaved; {out} B out, {back} B back on both; estimator + analytic IK per "
        f"sample ({bus_bench.ROBOT}); {report.lost[0]}/{report.lost[1]} of {report.sent} "
        f"samples unanswered (cellctl/raw), {report.overlaps} round trips overlapping the next"
    )
    print(report.table())
    print(report.ratio_line())
    if report.busy():
        print(
            "note: the machine was busy (round trips ran into the next sample); the p99s and "
            "their ratios say more about the load than the bus — run it again"
        )
    print(report.jitter_line())
    return 0


def _idle_cost(args: argparse.Namespace) -> int:
    if args.samples < 10:
        print("cellctl bench idle-cost: --samples must be at least 10")
        return 2
    report = idle_cost_bench.run(samples=args.samples)
    print(
        f"cellctl bench idle-cost — the robot's work per pose sample in one process, no bus "
        f"(decode, estimator update, X_BP̂ and IK, setpoint encoded; {bus_bench.ROBOT}), "
        f"{report.samples} samples per condition, conditions taking turns every "
        f"{idle_cost_bench.BLOCK} samples"
    )
    print(report.table())
    return 0
