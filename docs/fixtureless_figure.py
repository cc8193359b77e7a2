"""Draw docs/img/fixtureless.png — the ink on a moving, turning palette, with the tracker's
distortion uncalibrated and calibrated (and an ideal tracker for reference) — or measure the
figures of docs/fixtureless.md over several seeds.

    python docs/fixtureless_figure.py [OUTDIR]
    python docs/fixtureless_figure.py --table [--seeds 0 1 2 3 4 5] [--motions arc line walk]

A seed is the tracker's (its distortion field and jitter) and the calibration's stops; the
palette motion is the same for every seed.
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

from cellctl.fixtureless import (
    FixturelessSetup,
    calibrate,
    calibrate_with_report,
    run_fixtureless,
)
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.robots import load_arm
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


def table(seeds: list[int], motions: list[str], laps: float = 2.0) -> str:
    """The calibration per seed and the calibrated cell's tip error per seed and motion, as
    Markdown tables."""
    arm = load_arm("crs-a255")
    cal_rows, tip_rows = [], []
    for seed in seeds:
        base = FixturelessSetup(tracker=TrackerSpec(seed=seed), laps=laps)
        cal, rep = calibrate_with_report(arm, base, seed=seed)
        cal_rows.append(
            f"| {seed} | {rep.X_BS_position_error_mm:.2f} | {rep.distortion_mean_mm:.2f} | "
            f"{rep.X_BS_gauge_error_mm:.3f} | {rep.X_BS_angle_error_deg:.3f} | "
            f"{rep.residual_rms_mm:.3f} | {rep.residual_rms_deg:.3f} | "
            f"{rep.volume_position_error_rms_mm:.3f} | {rep.volume_angle_error_rms_deg:.3f} | "
            f"{rep.motion_seconds:.1f} |"
        )
        cells = []
        for kind in motions:
            setup = dataclasses.replace(
                base, motion=PaletteMotion(kind=kind, turn_rate=0.5), calibration=cal
            )
            r = run_fixtureless(arm, setup).report()
            cells.append(f"{r['tip_error_rms_mm']:.2f} / {r['tip_error_max_mm']:.2f}")
            print(f"seed {seed} {kind}: {cells[-1]}", file=sys.stderr, flush=True)
        tip_rows.append(f"| {seed} | " + " | ".join(cells) + " |")
    return "\n".join(
        [
            "| seed | X_BS [mm] | field mean [mm] | X_BS vs gauge [mm] | X_BS [°] "
            "| held-out [mm] | held-out [°] | volume [mm] | volume [°] | motion [s] |",
            "|---" * 10 + "|",
            *cal_rows,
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
    args = parser.parse_args()
    print(table(args.seeds, args.motions) if args.table else main(args.outdir))
