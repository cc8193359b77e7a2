"""`cellctl demo ellipse`: the seed ellipse drawn in a fixed frame, with its error printed."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from cellctl.cli.arguments import (
    MAX_SERVO_TICKS,
    check_budget,
    finite_float,
    nonnegative_float,
    positive_float,
)
from cellctl.cli.outputs import check_output, check_plot
from cellctl.control.arm_loop import ArmLoopConfig
from cellctl.demo import plot_run, run_ellipse
from cellctl.errors import ConfigError, UnreachableError
from cellctl.fixtureless import FixturelessSetup, calibrate, run_fixtureless
from cellctl.outputs import draw_figure, write_json
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.planning.paths import Ellipse
from cellctl.planning.setpoints import SetpointError
from cellctl.robots import load_arm
from cellctl.sensors.tracker import TrackerSpec

MIN_SETPOINTS = 10  # the figures need a settled stretch after the start-up transient


def register(sub: Any) -> None:
    p = sub.add_parser("demo", help="demonstrations")
    dsub = p.add_subparsers(dest="demo_command", required=True, metavar="WHICH")
    e = dsub.add_parser(
        "ellipse", help="the simulated arm draws the seed ellipse (50 × 30 mm) in a fixed frame"
    )
    e.add_argument("--robot", default="crs-a255")
    e.add_argument(
        "--rate", type=positive_float, default=1000.0, help="servo rate [Hz] (the seed ran 10000)"
    )
    e.add_argument(
        "--setpoint-rate",
        type=positive_float,
        help="IK and ruckig rate [Hz], dividing --rate (default: same)",
    )
    e.add_argument("--laps", type=positive_float, default=2.0, help="laps of the ellipse")
    e.add_argument(
        "--no-friction-ff", action="store_true", help="servo without friction feedforward"
    )
    e.add_argument("--plot", type=Path, help="write a PNG of the trace and the error")
    e.add_argument("--json", type=Path, help="write the figures as JSON")
    e.add_argument("--record", type=Path, help="write the robot's joint stream to this MCAP file")
    e.set_defaults(run=_ellipse)
    register_fixtureless(dsub)


def check_run_size(laps: float, period: float, rate: float, setpoint_rate: float) -> None:
    """Refuse before the run a setpoint rate that does not divide the servo rate, a run too
    short to measure or one of more than MAX_SERVO_TICKS, naming the options."""
    substeps = rate / setpoint_rate
    if substeps < 1.0 - 1e-9 or abs(substeps - round(substeps)) > 1e-9:
        raise ConfigError(
            f"--setpoint-rate {setpoint_rate:g} Hz must divide --rate {rate:g} Hz (a whole "
            "number of servo ticks per setpoint)"
        )
    check_budget(
        laps * period * rate,
        MAX_SERVO_TICKS,
        "servo ticks",
        f"--laps {laps:g} × {period:g} s a lap × {rate:g} Hz",
        "fewer --laps or a lower servo rate",
    )
    setpoints = round(laps * period * setpoint_rate)
    if setpoints < MIN_SETPOINTS:
        raise ConfigError(
            f"--laps {laps:g} is {setpoints} setpoints at {setpoint_rate:g} Hz; the error is "
            f"measured on at least {MIN_SETPOINTS}: more --laps (or a higher rate)"
        )


def _ellipse(args: argparse.Namespace) -> int:
    setpoint_rate = args.rate if args.setpoint_rate is None else args.setpoint_rate
    check_run_size(args.laps, Ellipse().period, args.rate, setpoint_rate)
    check_output(args.json, "--json")
    check_output(args.record, "--record")
    check_plot(args.plot)
    arm = load_arm(args.robot)
    config = ArmLoopConfig(
        rate_hz=args.rate,
        setpoint_rate_hz=args.setpoint_rate,
        friction_feedforward=not args.no_friction_ff,
    )
    record = None if args.record is None else str(args.record)
    run = run_ellipse(arm, laps=args.laps, config=config, progress=True, record=record)
    fig = run.figures()
    print(
        f"ellipse 50 × 30 mm, {args.laps:g} laps, servo {args.rate:,.0f} Hz, setpoints "
        f"{setpoint_rate:,.0f} Hz: tip error "
        f"RMS {fig['rms_mm']:.3f} mm, p95 {fig['p95_mm']:.3f} mm, max {fig['max_mm']:.3f} mm "
        f"(after the first {run.settle_s:g} s); {run.saturated_ticks} saturated ticks; "
        f"simulated {fig['real_time_factor']:.1f}× real time"
    )
    if args.json is not None:  # before the figure: a figure that fails must not cost it
        write_json(fig | {"laps": args.laps, "rate_hz": args.rate}, args.json, "--json")
    if args.plot is not None:
        failed = draw_figure(lambda path: plot_run(run, str(path)), args.plot)
        if failed is not None:
            print(f"cellctl: {failed}", file=sys.stderr)
            return 1
        print(f"plot: {args.plot}")
    return 0


def register_fixtureless(dsub: Any) -> None:
    f = dsub.add_parser(
        "fixtureless",
        help="the fixtureless cell in one process: moving palette, simulated tracker, estimator",
    )
    f.add_argument("--robot", default="crs-a255")
    f.add_argument("--motion", default="line", choices=PaletteMotion.KINDS, help="palette motion")
    f.add_argument("--speed", type=nonnegative_float, default=0.05, help="palette speed [m/s]")
    f.add_argument(
        "--turn", type=finite_float, default=0.0, help="peak turn rate of the stage [rad/s]"
    )
    f.add_argument("--ideal-tracker", action="store_true", help="no jitter, no distortion")
    f.add_argument("--no-distortion", action="store_true", help="jitter only")
    f.add_argument(
        "--calibrate", action="store_true", help="calibrate the tracker first (stop-and-go)"
    )
    f.add_argument("--laps", type=positive_float, default=2.0, help="laps of the ellipse")
    f.add_argument("--json", type=Path, help="write the report as JSON")
    f.set_defaults(run=_fixtureless)


def _fixtureless(args: argparse.Namespace) -> int:
    check_output(args.json, "--json")
    tracker = TrackerSpec(
        distortion=not (args.ideal_tracker or args.no_distortion), jitter=not args.ideal_tracker
    )
    setup = FixturelessSetup(
        motion=PaletteMotion(kind=args.motion, speed=args.speed, turn_rate=args.turn),
        tracker=tracker,
        laps=args.laps,
    )
    loop = setup.loop
    rate = loop.rate_hz
    check_run_size(args.laps, setup.ellipse.period, rate, loop.setpoint_rate_hz or rate)
    arm = load_arm(args.robot)
    extra: dict[str, float] = {}
    if args.calibrate:
        calibration = calibrate(arm, setup)
        setup = dataclasses.replace(setup, calibration=calibration)
        extra = {f"calibration_{k}": v for k, v in calibration.report().items()}
        print(
            f"tracker calibrated: residual {calibration.residual_after_mm:.3f} mm RMS "
            f"({calibration.residual_before_mm:.3f} mm with the rigid fit alone), "
            f"{calibration.residual_angle_after_deg:.3f}° RMS"
        )
    try:
        report = run_fixtureless(arm, setup, progress=True).report() | extra
    except (SetpointError, UnreachableError) as error:  # ruckig's or the IK's: name the option
        raise ConfigError(
            f"the arm cannot follow the palette moving {args.motion!r} at --speed "
            f"{args.speed:g} m/s, turning up to --turn {args.turn:g} rad/s (a lower --speed "
            f"or --turn): {error}"
        ) from None
    print(
        f"fixtureless ellipse on a palette moving '{args.motion}' at {args.speed * 1e3:g} mm/s, "
        f"turning up to {args.turn:g} rad/s; tracker {_tracker_name(args)}: "
        f"tip error RMS {report['tip_error_rms_mm']:.3f} mm, "
        f"max {report['tip_error_max_mm']:.3f} mm; "
        f"palette estimate RMS {report['palette_estimate_rms_mm']:.3f} mm"
    )
    if args.json is not None:
        extra_json = {"motion": args.motion, "speed": args.speed, "turn": args.turn}
        write_json(report | extra_json, args.json, "--json")
    return 0


def _tracker_name(args: argparse.Namespace) -> str:
    if args.ideal_tracker:
        return "ideal"
    if args.no_distortion:
        return "jitter"
    return "jitter + distortion" + (", calibrated" if args.calibrate else " (uncalibrated)")
