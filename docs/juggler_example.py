"""The worked example of docs/discrepancy.md: the juggler's tilt axis and its nonlinear friction.

    python docs/juggler_example.py [--quick] [--data-dir DIR] [--img-dir DIR]

The "true" axis is the tilt axis of the juggler report (seed 000) with the friction it found:
viscous friction growing as |v|^1.7. The given model is the one the report first built, with
linear viscous friction. The script runs the report's friction identification (a step sweep)
on the true axis through a 2π/4096 rad encoder, writes the runs and both models to DATA_DIR,
diagnoses the given model on the runs with `cellctl.identify.diagnose`, and draws
IMG_DIR/juggler-friction-id.png and IMG_DIR/juggler-diagnosis.png. `--quick` sweeps fewer,
shorter levels (tests/identify/test_experiments.py runs it that way).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from cellctl.effects import AxisModel, CoulombAsymmetric, TorqueSaturation, Viscous, ViscousPower
from cellctl.identify.diagnose import DiagnoseOptions, diagnose
from cellctl.identify.experiments import (
    SimulatedAxis,
    SteadyState,
    fit_friction_curve,
    save_runs,
    steady_state_curve,
    step_sweep,
)
from cellctl.identify.plot import plot_diagnosis
from cellctl.identify.runs import Run, load_run

DOCS = Path(__file__).resolve().parent
DATA_DIR = DOCS / "data" / "juggler"
IMG_DIR = DOCS / "img"

# The tilt axis (report Tables 1–3). The gain is N·Nm·KT·KA = 1.5 × 19.5 × 4.36e-2 × 0.1; the
# report prints 0.12573, a slip for 0.12753 (shared/seeds/README.md).
INERTIA = 0.0131  # [kg·m²] Table 1
GAIN = 1.5 * 19.5 * 4.36e-2 * 0.1  # [N·m/V] = 0.12753
FC_POS, FC_NEG = 0.0156, 0.0294  # [N·m] Table 3, Coulomb positive / negative
B_LINEAR = 0.0436  # [N·m·s/rad] Table 3, average viscous
DELTA = 1.7  # [1] the exponent the report found (§5.1)
V_MID = 1.5  # [rad/s] the middle of the steady speeds the sweep reaches (about 0.3–2.9 rad/s)
B_POWER = B_LINEAR * V_MID ** (1.0 - DELTA)  # [N·m·(s/rad)^1.7]: b·V_MID^1.7 = B_LINEAR·V_MID
V_MAX = 12.8  # [rad/s] Table 1, maximum speed of the tilt motor
TAU_MAX = 10.0 * GAIN  # [N·m] an assumed ±10 V amplifier range: the report gives no stall torque

DT = 1e-3  # [s] the report's sampling time
QUANTUM = 2 * math.pi / 4096  # [rad] per encoder count
LEVELS = (-1.7, 1.7, 34)  # [V] Appendix E: min_voltage, max_voltage, id_ns
KICK, KICK_S = 5.0, 0.25  # [V], [s] Appendix E: impulse = 5·sign(voltage), step time 0.25 s
HOLD_S = 3.0  # [s] the report held 10 s; 3 s settles every level here (slowest τ ≈ 0.6 s)
SIDES = ("positive", "negative")
# --quick: a test-sized sweep, its hold the full one's (2 s left the slowest level 13 % above
# its steady speed, which the step sweep's settling check refuses)
QUICK_LEVELS, QUICK_HOLD_S = (-1.7, 1.7, 12), HOLD_S


def models() -> tuple[AxisModel, AxisModel]:
    """(given, true): the report's first model and the axis with its |v|^1.7 friction."""
    saturation = TorqueSaturation(tau_max=TAU_MAX, v_max=V_MAX)
    coulomb = CoulombAsymmetric(fc_pos=FC_POS, fc_neg=FC_NEG)
    given = AxisModel(
        "juggler-tilt", "u", "q", INERTIA, GAIN, (coulomb, Viscous(b=B_LINEAR), saturation)
    )
    true = given.replace(
        name="juggler-tilt-true",
        effects=(coulomb, ViscousPower(b=B_POWER, delta=DELTA), saturation),
    )
    return given, true


def sweep(model: AxisModel, levels: np.ndarray, hold_s: float) -> list[Run]:
    """The report's step sweep (Appendix E) on a simulated axis through the encoder."""
    rig = SimulatedAxis(model, DT, QUANTUM)
    return step_sweep(rig, levels, hold_s=hold_s, kick=KICK, kick_s=KICK_S)


def draw_friction_id(
    path: Path,
    curves: dict[str, SteadyState],
    true: AxisModel,
    given: AxisModel,
    corrected: AxisModel,
) -> None:
    """The report's friction-ID plot (its Fig. 4 and 29) and the friction torque it implies."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 5))
    styles: dict[str, dict[str, Any]] = {
        "measured": dict(ls="none", marker="x", color="k", ms=7),
        "given model": dict(ls="--", marker=".", color="C3"),
        "corrected model": dict(ls="-", marker=".", color="C0"),
    }
    for label, curve in curves.items():
        left.plot(curve.velocities, curve.levels, label=label, **styles[label])
    left.axhline(0.0, color="0.6", lw=0.8)
    left.axvline(0.0, color="0.6", lw=0.8)
    left.set(
        xlabel="steady-state velocity [rad/s]",
        ylabel="step voltage [V]",
        title="friction ID: the step sweep on the axis and on each model",
    )
    left.legend()

    measured = curves["measured"]
    moving = np.abs(measured.velocities) > 0.1
    right.plot(
        measured.velocities[moving],
        GAIN * measured.levels[moving],
        "kx",
        ms=7,
        label="measured: gain·level at steady state",
    )
    v = np.linspace(-3.2, 3.2, 641)
    for model, style, label in (
        (true, ":", "true (|v|^1.7)"),
        (given, "C3--", "given (linear viscous)"),
        (corrected, "C0-", "corrected (as diagnosed)"),
    ):
        right.plot(v, np.asarray(model.friction_torque(0.0, v)), style, lw=1.6, label=label)
    linear = fit_friction_curve(measured.levels, measured.velocities, GAIN)
    for d, fit in ((1.0, linear.positive), (-1.0, linear.negative)):
        s = np.linspace(0.0, 3.2, 50)
        right.plot(d * s, d * (fit.coulomb + fit.viscous * s), color="0.55", lw=1.0)
    right.plot([], [], color="0.55", lw=1.0, label="straight lines fitted per direction")
    right.axhline(0.0, color="0.6", lw=0.8)
    right.axvline(0.0, color="0.6", lw=0.8)
    right.set(
        xlabel="velocity [rad/s]",
        ylabel="friction torque [N·m]",
        title="the friction it implies",
    )
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(
    data_dir: Path = DATA_DIR, img_dir: Path = IMG_DIR, *, quick: bool = False
) -> dict[str, Any]:
    """Run the example; return (and print) the numbers docs/discrepancy.md quotes."""
    start = time.perf_counter()
    low, high, count = QUICK_LEVELS if quick else LEVELS
    hold_s = QUICK_HOLD_S if quick else HOLD_S
    levels = np.linspace(low, high, int(count))
    given, true = models()
    data_dir.mkdir(parents=True, exist_ok=True)
    img_dir.mkdir(parents=True, exist_ok=True)
    given.save(data_dir / "given.toml")
    true.save(data_dir / "true.toml")
    comment = (
        f"step sweep: kick {KICK:g} × sgn(level) for {KICK_S:g} s, then the level held "
        f"{hold_s:g} s\nsimulated rig: model {true.name!r}, dt {DT:g} s, encoder "
        f"{QUANTUM:.6g} per count, 5 substeps"
    )
    paths = save_runs(sweep(true, levels, hold_s), data_dir, given, comment)
    runs = [load_run(p, given.input, given.coordinate) for p in paths]  # what diagnose reads

    options = DiagnoseOptions()
    diagnosis = diagnose(given, runs, options)
    plot_diagnosis(diagnosis, runs, str(img_dir / "juggler-diagnosis.png"), options)

    curves = {
        "measured": steady_state_curve(runs),
        "given model": steady_state_curve(sweep(given, levels, hold_s)),
        "corrected model": steady_state_curve(sweep(diagnosis.corrected, levels, hold_s)),
    }
    draw_friction_id(img_dir / "juggler-friction-id.png", curves, true, given, diagnosis.corrected)

    measured = curves["measured"]
    linear = fit_friction_curve(measured.levels, measured.velocities, GAIN)
    power = fit_friction_curve(measured.levels, measured.velocities, GAIN, power=True)
    speeds = np.abs(measured.velocities[np.abs(measured.velocities) > 0.1])
    summary: dict[str, Any] = {
        "true": {"b": B_POWER, "delta": DELTA, "v_mid": V_MID},
        "steady_speeds": [float(speeds.min()), float(speeds.max())],
        "named": diagnosis.named,
        "dropped": diagnosis.dropped,
        "gap_before": diagnosis.gap_before,
        "gap_after": diagnosis.gap_after,
        "disagreement": [d.to_dict() for d in diagnosis.disagreement],
        "moves": diagnosis.history,
        "linear_fit": {side: getattr(linear, side)._asdict() for side in SIDES},
        "power_fit": {side: getattr(power, side)._asdict() for side in SIDES},
        "steady_rms_velocity": {
            label: float(np.sqrt(np.mean((c.velocities - measured.velocities) ** 2)))
            for label, c in curves.items()
            if label != "measured"
        },
        "runs": len(runs),
        "samples": sum(len(r) for r in runs),
        "seconds": time.perf_counter() - start,
    }
    print(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="12 levels held 2 s (a test run)")
    parser.add_argument("--data-dir", type=Path, default=DATA_DIR, help="models and runs")
    parser.add_argument("--img-dir", type=Path, default=IMG_DIR, help="the two figures")
    args = parser.parse_args()
    main(args.data_dir, args.img_dir, quick=args.quick)
