"""`cellctl experiment step-sweep|sine|free-decay`: identification experiments on a simulated rig.

The rig is the "true" axis of a model file (plant-model.md), simulated with a quantized encoder;
the runs are written as CSV in the contract's form, ready for `cellctl model diagnose`, and what
each experiment's own fit finds is printed. Driving a real bench (a `--rig DRIVER` option) is
out of scope here: a driver implementing `cellctl.identify.experiments.AxisRig` would take the
simulated rig's place unchanged.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cellctl.cli.arguments import (
    check_budget,
    finite_float,
    nonnegative_float,
    positive_float,
    positive_int,
    positive_limit,
)
from cellctl.cli.outputs import check_output
from cellctl.effects import AxisModel, load_axis_model
from cellctl.identify.derivatives import MIN_SAMPLES
from cellctl.identify.experiments import (
    STEADY_TAIL_S,
    V_MIN,
    ExperimentError,
    SimulatedAxis,
    fit_free_decay,
    fit_friction_curve,
    fit_inertia_friction,
    free_decay,
    pd_gains,
    run_names,
    save_runs,
    sine_excitation,
    steady_state_curve,
    step_sweep,
)

BANDWIDTH_HZ = 8.0  # [Hz] the sine experiment's default PD bandwidth
ENCODER_QUANTUM = 2 * math.pi / 4096  # [rad] default resolution: a 1024-line encoder, ×4
# Plant steps one command may take: the default step sweep is 722,500 (34 levels × 4,250
# samples × 5 substeps, 12 s here), so 1e8 is about half an hour; --dt 1e-9 or a billion
# levels asked for hours or days, in a loop that shows no progress.
MAX_PLANT_STEPS = 1e8
BUDGET_ADVICE = "fewer or shorter runs, a longer --dt or fewer --substeps"


def register(sub: Any) -> None:
    p = sub.add_parser(
        "experiment", help="identification experiments on a simulated rig, written as CSV runs"
    )
    esub = p.add_subparsers(dest="experiment_command", required=True, metavar="EXPERIMENT")

    s = esub.add_parser(
        "step-sweep",
        help="the juggler's friction ID: open-loop levels, each after a kick, steady velocity",
    )
    _rig_arguments(s)
    s.add_argument(
        "--levels",
        type=finite_float,
        nargs=3,
        default=(-1.7, 1.7, 34),
        metavar=("LOW", "HIGH", "COUNT"),
        help="COUNT input levels evenly from LOW to HIGH (default: the report's -1.7 1.7 34); "
        "argparse reads -1e6 as an option: write -1000000",
    )
    s.add_argument(
        "--hold", type=positive_float, default=4.0, help="seconds each level is held [s]"
    )
    s.add_argument(
        "--kick",
        type=nonnegative_float,
        help="kick magnitude, input unit (default: 3 × the largest |level|)",
    )
    s.add_argument("--kick-time", type=nonnegative_float, default=0.25, help="kick duration [s]")
    s.add_argument(
        "--tail",
        type=positive_float,
        default=STEADY_TAIL_S,
        help="steady-state averaging tail [s], shorter than --hold",
    )
    s.add_argument(
        "--v-min", type=nonnegative_float, default=V_MIN, help="slowest point fitted [unit/s]"
    )
    s.add_argument(
        "--v-max", type=positive_limit, default=math.inf, help="fastest point fitted [unit/s]"
    )
    s.add_argument("--power", action="store_true", help="also fit a power-law exponent of |v|")
    s.set_defaults(run=_step_sweep)

    n = esub.add_parser(
        "sine", help="the CRS paper's closed-loop sine tracking; inertia + friction by NLS"
    )
    _rig_arguments(n)
    n.add_argument(
        "--frequencies",
        type=positive_float,
        nargs="+",
        default=(0.5, 1.0, 2.0, 5.0),
        help="reference frequencies [rad/s] (default: 0.5 1 2 5, the paper's range)",
    )
    n.add_argument(
        "--amplitude", type=positive_float, default=1.0, help="reference amplitude [rad] or [m]"
    )
    n.add_argument(
        "--seconds-each",
        type=positive_float,
        help="seconds per frequency (default: 2 periods, ≥ 4 s)",
    )
    n.add_argument(
        "--kp",
        type=nonnegative_float,
        help="proportional gain [input/rad] (default: from --bandwidth)",
    )
    n.add_argument("--kd", type=nonnegative_float, help="derivative gain [input/(rad/s)]")
    n.add_argument(
        "--bandwidth",
        type=positive_float,
        help=f"PD poles [Hz] from the model's inertia and gain (default {BANDWIDTH_HZ:g}), "
        "instead of --kp/--kd",
    )
    n.add_argument(
        "--u-max",
        type=positive_limit,
        default=math.inf,
        help="input limit, input unit (default inf: none)",
    )
    n.set_defaults(run=_sine)

    f = esub.add_parser(
        "free-decay", help="the pendulum's free decay: release from rest at q0 with u = 0"
    )
    _rig_arguments(f)
    f.add_argument("--q0", type=finite_float, default=1.0, help="release position [rad] or [m]")
    f.add_argument("--seconds", type=positive_float, default=20.0, help="record length [s]")
    f.add_argument("--no-coulomb", action="store_true", help="fit viscous friction alone")
    f.set_defaults(run=_free_decay)


def _rig_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--model", type=Path, required=True, help="the simulated rig's true axis model (TOML)"
    )
    p.add_argument(
        "--out-dir",
        type=_out_dir,
        required=True,
        help="directory for the runs (created; RUN.csv each)",
    )
    p.add_argument("--dt", type=positive_float, default=1e-3, help="sample period [s]")
    p.add_argument(
        "--quantum",
        type=nonnegative_float,
        default=ENCODER_QUANTUM,
        help=f"encoder resolution [rad] or [m] (default 2π/4096 = {ENCODER_QUANTUM:.6g})",
    )
    p.add_argument("--substeps", type=positive_int, default=5, help="plant steps per sample")


def _out_dir(text: str) -> Path:
    if not text.strip():  # Path("") is the current folder: the runs were written there
        raise argparse.ArgumentTypeError("an empty path; name a folder for the runs")
    return Path(text)


def _rig(args: argparse.Namespace, model: AxisModel) -> SimulatedAxis:
    return SimulatedAxis(model, args.dt, args.quantum, args.substeps)


def _rig_comment(args: argparse.Namespace, model: AxisModel) -> str:
    return (
        f"simulated rig: model {model.name!r}, dt {args.dt:g} s, encoder "
        f"{args.quantum:.6g} per count, {args.substeps} substeps"
    )


def _samples(seconds: float, option: str, dt: float) -> float:
    """The samples `seconds` [s] (given as `option`) hold at `dt`, at least MIN_SAMPLES; a
    float, so that an absurd length reaches the budget's check instead of overflowing."""
    n = seconds / dt
    if n < MIN_SAMPLES - 0.5:  # the experiments round: 15.5 samples is 16
        raise ExperimentError(
            f"{option} {seconds:g} s is {round(n)} samples of --dt {dt:g} s; it must hold at "
            f"least {MIN_SAMPLES}"
        )
    return n


def _check_budget(args: argparse.Namespace, samples: float, runs: str) -> None:
    """Refuse an experiment of more than MAX_PLANT_STEPS, before it starts."""
    check_budget(
        samples * args.substeps,
        MAX_PLANT_STEPS,
        "plant steps",
        f"{runs} × {args.substeps} substeps",
        BUDGET_ADVICE,
    )


def _check_out_dir(out_dir: Path, name: str, written: Sequence[str]) -> None:
    """The runs' folder can be made, and holds no runs of this experiment's name that it would
    not overwrite: `model diagnose DIR/step_*.csv` would mix two experiments' runs."""
    check_output(out_dir, "--out-dir", directory=True)
    if not out_dir.is_dir():
        return
    stale = sorted(p.name for p in out_dir.glob(f"{name}_*.csv") if p.stem not in written)
    if stale:
        shown = ", ".join(stale[:3]) + (", …" if len(stale) > 3 else "")
        raise ExperimentError(
            f"--out-dir {out_dir}: holds {len(stale)} {name} run(s) from an earlier experiment "
            f"that this one would not overwrite ({shown}); `model diagnose` on "
            f"{out_dir / name}_*.csv would mix the two: remove them or choose another --out-dir"
        )


def _written(paths: list[Path], out_dir: Path) -> None:
    print(f"  wrote {len(paths)} runs to {out_dir}")


def _step_sweep(args: argparse.Namespace) -> int:
    low, high, count = args.levels
    if count < 2 or count != int(count):
        raise ExperimentError(f"--levels: COUNT must be an integer ≥ 2, got {count:g}")
    n_hold = _samples(args.hold, "--hold", args.dt)
    if args.tail / args.dt < 0.5:
        raise ExperimentError(f"--tail {args.tail:g} s is less than one sample (--dt {args.dt:g})")
    if round(args.tail / args.dt) >= round(n_hold):
        raise ExperimentError(
            f"--tail {args.tail:g} s is not shorter than --hold {args.hold:g} s: the steady "
            "velocity is measured over the last --tail of each held level"
        )
    per_run = args.kick_time / args.dt + n_hold
    _check_budget(args, count * per_run, f"{count:g} levels × {per_run:.4g} samples")
    _check_out_dir(args.out_dir, "step", run_names("step", int(count)))
    model = load_axis_model(args.model)
    levels = np.linspace(low, high, int(count))
    kick = 3.0 * float(np.max(np.abs(levels))) if args.kick is None else args.kick
    runs = step_sweep(_rig(args, model), levels, hold_s=args.hold, kick=kick, kick_s=args.kick_time)
    comment = (
        f"step sweep: kick {kick:g} × sgn(level) for {args.kick_time:g} s, then the level held "
        f"{args.hold:g} s\n{_rig_comment(args, model)}"
    )
    paths = save_runs(runs, args.out_dir, model, comment)
    curve = steady_state_curve(runs, tail_s=args.tail)
    print(f"{model.name}: step sweep, {len(runs)} levels from {low:g} to {high:g} {model.input}")
    for u, v in zip(curve.levels, curve.velocities, strict=True):
        print(f"  level {u:+8.4f}: steady velocity {v:+9.4f}")
    fits = [("linear", fit_friction_curve(*curve, model.gain, v_min=args.v_min, v_max=args.v_max))]
    if args.power:
        power = fit_friction_curve(
            *curve, model.gain, v_min=args.v_min, v_max=args.v_max, power=True
        )
        fits.append(("power law", power))
    for label, fit in fits:
        print(f"  {label} fit:")
        for side, d in (("+", fit.positive), ("−", fit.negative)):
            print(
                f"    {side}: Coulomb {d.coulomb:.5g}, viscous {d.viscous:.5g}, delta "
                f"{d.delta:.4g} ({d.points} points, RMS {d.rms:.3g})"
            )
    _written(paths, args.out_dir)
    return 0


def _sine(args: argparse.Namespace) -> int:
    if (args.kp is None) != (args.kd is None):
        raise ExperimentError("give both --kp and --kd, or neither (then --bandwidth sets them)")
    if args.kp is not None and args.bandwidth is not None:
        raise ExperimentError("--bandwidth sets --kp and --kd: give the bandwidth or the gains")
    seconds = [
        max(4.0 * math.pi / w, 4.0) if args.seconds_each is None else args.seconds_each
        for w in args.frequencies
    ]
    option = "--seconds-each" if args.seconds_each is not None else "the default run of"
    samples = sum(_samples(x, option, args.dt) for x in seconds)
    _check_budget(args, samples, f"{len(seconds)} runs of {samples / len(seconds):.4g} samples")
    _check_out_dir(args.out_dir, "sine", run_names("sine", len(seconds)))
    model = load_axis_model(args.model)
    if args.kp is None:
        bandwidth = BANDWIDTH_HZ if args.bandwidth is None else args.bandwidth
        kp, kd = pd_gains(model.inertia, model.gain, bandwidth)
    else:
        kp, kd = args.kp, args.kd
    runs = sine_excitation(
        _rig(args, model),
        args.frequencies,
        args.amplitude,
        seconds_each=args.seconds_each,
        kp=kp,
        kd=kd,
        u_max=args.u_max,
    )
    comment = (
        f"closed-loop sine tracking, amplitude {args.amplitude:g}, kp {kp:.6g}, kd {kd:.6g}\n"
        f"{_rig_comment(args, model)}"
    )
    paths = save_runs(runs, args.out_dir, model, comment)
    fit = fit_inertia_friction(runs, model)  # its gain, delay, deadzone, limits and gravity
    freqs = ", ".join(f"{w:g}" for w in args.frequencies)
    print(f"{model.name}: sine tracking at {freqs} rad/s, kp {kp:.4g}, kd {kd:.4g}")
    print(
        f"  fitted: inertia {fit.inertia:.5g}, Coulomb +{fit.fc_pos:.5g} / −{fit.fc_neg:.5g}, "
        f"viscous {fit.b:.5g} ({fit.samples:,} samples, RMS {fit.rms:.3g})"
    )
    _written(paths, args.out_dir)
    return 0


def _free_decay(args: argparse.Namespace) -> int:
    samples = _samples(args.seconds, "--seconds", args.dt)
    _check_budget(args, samples, f"{samples:.4g} samples")
    _check_out_dir(args.out_dir, "free_decay", ["free_decay"])
    model = load_axis_model(args.model)
    run = free_decay(_rig(args, model), args.q0, args.seconds)
    comment = f"free decay from rest at {args.q0:g}, u = 0\n{_rig_comment(args, model)}"
    paths = save_runs([run], args.out_dir, model, comment)
    fit = fit_free_decay(run, model, coulomb=not args.no_coulomb)
    print(f"{model.name}: free decay from {args.q0:g}, {args.seconds:g} s")
    print(
        f"  fitted: viscous {fit.b:.5g}, Coulomb {fit.fc:.5g} ({fit.swings} half swings, "
        f"RMS {fit.rms:.3g})"
    )
    _written(paths, args.out_dir)
    return 0
