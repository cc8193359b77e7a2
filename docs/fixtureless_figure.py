"""Draw docs/img/fixtureless.png — the ink on a moving, turning palette, with the tracker's
distortion uncalibrated and calibrated (and an ideal tracker for reference) — or measure the
figures of docs/fixtureless.md over several seeds.

    python docs/fixtureless_figure.py [OUTDIR]
    python docs/fixtureless_figure.py --table [--seeds 0 1 2 3 4 5] [--motions arc line walk]
        [--methods registration tracker]

A seed is the tracker's (its distortion field and jitter) and the calibration's stops and
touches; the palette motion is the same for every seed. `--methods`: the calibrations measured
(registration: the source's marks touched first, the default; tracker: the tracker alone); the
cell's tip error is run with the first.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from cellctl.calibration import (
    METHODS,
    X_TR_DEFAULT,
    CalibrationReport,
    TrackerCalibration,
    calibrate_simulated_cell,
    default_collection,
)
from cellctl.fixtureless import FixturelessSetup, calibrate, run_fixtureless
from cellctl.geometry import rot_z, transform
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.robots import Arm, load_arm
from cellctl.sensors.tracker import TrackerSpec


def main(outdir: Path, laps: float = 2.0) -> Path:
    arm = load_arm("crs-a255")
    base = FixturelessSetup(motion=PaletteMotion(kind="arc", turn_rate=0.5), laps=laps)
    cases = [
        (
            "ideal tracker",
            dataclasses.replace(base, tracker=TrackerSpec(distortion=False, jitter=False)),
        ),
        ("Fastrak-like, uncalibrated", base),
        ("Fastrak-like, calibrated", dataclasses.replace(base, calibration=calibrate(arm, base))),
    ]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), sharex=True, sharey=True)
    for ax, (name, setup) in zip(axes, cases, strict=True):
        run = run_fixtureless(arm, setup)
        keep = run.t >= run.settle_s
        r = run.report()
        ax.plot(
            run.path_P[:, 0] * 1e3,
            run.path_P[:, 1] * 1e3,
            "k--",
            lw=1,
            label="task (palette frame)",
        )
        ax.plot(run.tip_P[keep, 0] * 1e3, run.tip_P[keep, 1] * 1e3, "C0", lw=0.8, label="ink")
        ax.set(
            title=(
                f"{name}\ntip error {r['tip_error_rms_mm']:.2f} mm RMS, "
                f"{r['tip_error_max_mm']:.2f} mm max"
            ),
            xlabel="x_P [mm]",
            aspect="equal",
        )
        inset = ax.inset_axes((0.3, 0.33, 0.4, 0.3))
        e = np.linalg.norm(run.tip_P - run.path_P, axis=1)[keep] * 1e3
        inset.plot(run.t[keep], e, "C1", lw=0.6)
        inset.set_title("|tip − task| [mm]", fontsize=7)
        inset.tick_params(labelsize=6)
    axes[0].set_ylabel("y_P [mm]")
    axes[0].legend(loc="lower left", fontsize=8)
    fig.suptitle(
        "The seed ellipse on a palette moving on an arc at 50 mm/s, turning ±15° (0.5 rad/s peak)"
    )
    fig.tight_layout()
    outdir.mkdir(parents=True, exist_ok=True)
    out = outdir / "fixtureless.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _calibrate(
    arm: Arm, setup: FixturelessSetup, seed: int, method: str
) -> tuple[TrackerCalibration, CalibrationReport]:
    """What `cellctl.fixtureless.calibrate_with_report` does, with the method chosen."""
    return calibrate_simulated_cell(
        arm,
        setup.tracker,
        setup.X_BS,
        setup.X_BW,
        X_TR_true=X_TR_DEFAULT,
        collection=default_collection(setup.X_BW, seed=seed),
        method=method,  # type: ignore[arg-type]
    )


def _pose_difference_um(a: TrackerCalibration, b: TrackerCalibration, seed: int) -> float:
    """[µm] the largest difference of X_BS·D⁻¹(X_SR) between two calibrations: what the cell
    sees, for level readings anywhere in the correction's box at any heading."""
    assert a.correction is not None
    rng = np.random.default_rng(seed)
    c, h = a.correction.center, a.correction.half_size
    worst = 0.0
    points, yaws = c + h * rng.uniform(-1, 1, (200, 3)), rng.uniform(-np.pi, np.pi, 200)
    for p, yaw in zip(points, yaws, strict=True):
        X = transform(rot_z(float(yaw)), p)
        d = (a.X_BS @ a.correct(X))[:3, 3] - (b.X_BS @ b.correct(X))[:3, 3]
        worst = max(worst, float(np.linalg.norm(d)))
    return 1e6 * worst


def table(seeds: list[int], motions: list[str], methods: list[str], laps: float = 2.0) -> str:
    """The calibration per seed and method, and the calibrated cell's tip error per seed and
    motion (with the first method's calibration), as Markdown tables."""
    arm = load_arm("crs-a255")
    reg_rows, trk_rows, tip_rows = [], [], []
    for seed in seeds:
        base = FixturelessSetup(tracker=TrackerSpec(seed=seed), laps=laps)
        cals = {m: _calibrate(arm, base, seed, m) for m in methods}
        if "registration" in cals:
            _, rep = cals["registration"]
            reg_rows.append(
                f"| {seed} | {rep.X_BS_position_error_mm:.3f} | {rep.X_BS_angle_error_deg:.4f} | "
                f"{rep.registration_X_BS_position_error_mm:.3f} | "
                f"{rep.registration_X_BS_angle_error_deg:.3f} | "
                f"{rep.registration_residual_mm:.3f} | "
                f"{rep.residual_rms_mm:.3f} | {rep.residual_rms_deg:.3f} | "
                f"{rep.volume_position_error_rms_mm:.3f} | {rep.volume_angle_error_rms_deg:.3f} | "
                f"{rep.registration_motion_seconds:.1f} + {rep.collection_motion_seconds:.1f} "
                f"= {rep.motion_seconds:.1f} |"
            )
        if "tracker" in cals:
            cal, rep = cals["tracker"]
            same = (
                f"{_pose_difference_um(cals['registration'][0], cal, seed):.3f}"
                if "registration" in cals
                else "–"
            )
            trk_rows.append(
                f"| {seed} | {rep.X_BS_position_error_mm:.2f} | {rep.distortion_mean_mm:.2f} | "
                f"{rep.X_BS_gauge_error_mm:.3f} | {rep.X_BS_angle_error_deg:.3f} | "
                f"{rep.residual_rms_mm:.3f} | {rep.volume_position_error_rms_mm:.3f} | "
                f"{rep.volume_angle_error_rms_deg:.3f} | {rep.motion_seconds:.1f} | {same} |"
            )
        cal = cals[methods[0]][0]
        cells = []
        for kind in motions:
            setup = dataclasses.replace(
                base, motion=PaletteMotion(kind=kind, turn_rate=0.5), calibration=cal
            )
            r = run_fixtureless(arm, setup).report()
            cells.append(f"{r['tip_error_rms_mm']:.2f} / {r['tip_error_max_mm']:.2f}")
            print(f"seed {seed} {kind}: {cells[-1]}", file=sys.stderr, flush=True)
        tip_rows.append(f"| {seed} | " + " | ".join(cells) + " |")
    out: list[str] = []
    if reg_rows:
        out += [
            "| seed | X_BS [mm] | X_BS [°] | marks alone [mm] | marks alone [°] | marks RMS [mm] "
            "| held-out [mm] | held-out [°] | volume [mm] | volume [°] "
            "| motion: touches + stops [s] |",
            "|---" * 11 + "|",
            *reg_rows,
            "",
        ]
    if trk_rows:
        out += [
            "| seed | X_BS [mm] | field mean [mm] | X_BS vs gauge [mm] | X_BS [°] "
            "| held-out [mm] | volume [mm] | volume [°] | motion [s] | vs registration [µm] |",
            "|---" * 10 + "|",
            *trk_rows,
            "",
        ]
    return "\n".join(
        [
            *out,
            f"({methods[0]})",
            "",
            "| seed | " + " | ".join(f"{m}: RMS / max [mm]" for m in motions) + " |",
            "|---" * (len(motions) + 1) + "|",
            *tip_rows,
        ]
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("outdir", nargs="?", type=Path, default=Path(__file__).parent / "img")
    parser.add_argument("--table", action="store_true", help="measure over seeds instead")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    parser.add_argument("--motions", nargs="+", default=["arc", "line", "walk"])
    parser.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    args = parser.parse_args()
    print(table(args.seeds, args.motions, args.methods) if args.table else main(args.outdir))
