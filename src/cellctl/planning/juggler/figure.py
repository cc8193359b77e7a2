"""The juggler's planning pictures: the throw (the report's Figs. 8-10 and 15-16) and its
feasibility against the speed-torque line (Figs. 12 and 14).

    python -m cellctl.planning.juggler.figure [--out docs/images]

writes juggler-throw.png and juggler-feasibility.png.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from cellctl.dynamics.juggler.geometry import ArmGeometry
from cellctl.dynamics.juggler.parameters import RigParameters
from cellctl.planning.juggler.feasibility import RESERVE, check
from cellctl.planning.juggler.piecewise import plan_piecewise
from cellctl.planning.juggler.plan import ThrowPlan
from cellctl.planning.juggler.release import forward_goal, vertical_goal
from cellctl.planning.juggler.smooth import plan_ruckig


def draw_throw(path: Path, plans: dict[str, ThrowPlan]) -> None:
    """Tilt position, velocity and acceleration of each plan, the release marked."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for (label, plan), color in zip(plans.items(), ("C0", "C3", "C2", "C1"), strict=False):
        t = plan.times()
        for ax, values in zip(axes, plan.tilt, strict=True):
            ax.plot(t, values, color=color, lw=1.3, label=label)
            ax.axvline(plan.release_time, color=color, lw=0.7, ls=":")
    for ax, unit in zip(
        axes, ("tilt [rad]", "tilt speed [rad/s]", "tilt accel. [rad/s²]"), strict=True
    ):
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title("the throw: lower, recoil, accelerate, release (dotted), brake, return, wait")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_feasibility(path: Path, plans: dict[str, ThrowPlan], params: RigParameters) -> None:
    """Speed against needed torque (Fig. 12), the ball-held part bold (Fig. 14), the line."""
    fig, ax = plt.subplots(figsize=(9, 6))
    line = params.speed_torque(params.tilt_gear)
    # |τ| ≤ tau_max·clip(1 − sgn(τ)·v/v_max, 0, 1): the line where torque and speed agree in
    # sign, the stall torque where they oppose (braking).
    tm, vm = line.tau_max, line.v_max
    edge = np.array([(-tm, vm), (0, vm), (tm, 0), (tm, -vm), (0, -vm), (-tm, 0), (-tm, vm)])
    ax.plot(
        edge[:, 0],
        edge[:, 1],
        "k-",
        lw=1.6,
        label="speed-torque limit (Fig. 12's line through the 3:2 gear)",
    )
    ax.plot(
        RESERVE * edge[:, 0],
        RESERVE * edge[:, 1],
        "k--",
        lw=0.9,
        label=f"{RESERVE:.0%} of it: the most a plan may use with the ball held",
    )
    for sign in (1.0, -1.0):
        ax.axhline(
            sign * params.tilt_max_speed,
            color="C4",
            lw=1.2,
            ls="-.",
            label=f"tilt maximum speed ±{params.tilt_max_speed} rad/s (Table 1)"
            if sign > 0
            else None,
        )
    for (label, plan), color in zip(plans.items(), ("C0", "C3", "C2", "C1"), strict=False):
        f = check(plan, params)
        k = plan.release_index
        verdict = "feasible" if f.feasible else "REFUSED"
        ax.plot(f.tilt.torque[k:], f.tilt.speed[k:], color=color, lw=0.8, alpha=0.6)
        ax.plot(
            f.tilt.torque[:k],
            f.tilt.speed[:k],
            color=color,
            lw=2.0,
            alpha=0.85,
            label=f"{label}: {verdict}",
        )
    ax.axhline(0, color="0.7", lw=0.7)
    ax.axvline(0, color="0.7", lw=0.7)
    ax.set(
        xlabel="torque needed at the tilt axis [N·m]",
        ylabel="tilt speed [rad/s]",
        title="feasibility of the throw (bold: the ball in the cradle; thin: after release)",
    )
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cellctl.planning.juggler.figure")
    parser.add_argument("--out", type=Path, default=Path("docs/images"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    p = RigParameters()
    arm = ArmGeometry(p.throw_radius, p.pan_offset)
    v1 = vertical_goal(arm, 1.0, p.g)
    plans = {
        "vertical 1 m, the report's pieces": plan_piecewise(v1),
        "vertical 1 m, ruckig": plan_ruckig(v1),
        "forward 1 s flight, ruckig": plan_ruckig(forward_goal(arm, 1.0, p.g)),
    }
    draw_throw(args.out / "juggler-throw.png", dict(list(plans.items())[:2]))
    plans["vertical 2 m, ruckig"] = plan_ruckig(vertical_goal(arm, 2.0, p.g))
    draw_feasibility(args.out / "juggler-feasibility.png", plans, p)
    print(f"wrote {args.out / 'juggler-throw.png'} and {args.out / 'juggler-feasibility.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
