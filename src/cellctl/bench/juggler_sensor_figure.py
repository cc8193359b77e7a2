"""The ball sensor at work on forward throws: how far the controller's predicted landing is from
the ball's true path, over the flight, aimed by the encoders alone and refined by the ball
tracker; and the pan the cradle really followed.

The ball comes down nearly along the cradle sphere, so where on its path it meets the sphere
moves a lot for a small error; a cradle anywhere on the path catches it. The error drawn is
therefore the predicted point's distance from the true path (the flight the rig simulated,
continued ballistically past the catch), not from the point where the ball crossed the hoop.

    python -m cellctl.bench.juggler_sensor_figure [--out docs/images] [--throws 5] [--seed 0]

writes juggler-sensor.png (perturbations on, the campaign's defaults).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from cellctl.control.juggler.campaign import Campaign, CampaignConfig
from cellctl.dynamics.juggler.ball import BallState, flight
from cellctl.geometry import Array

Trace = tuple[Array, Array, Array, Array, bool]  # t, landing error, pan, pan reference, caught


def traces(*, sensor: bool, throws: int, seed: int) -> list[Trace]:
    """Each forward throw's predicted-landing error [m] and pan [rad] from its release on."""
    campaign = Campaign(
        CampaignConfig(throws=throws, throw="forward", seed=seed, ball_sensor=sensor)
    )
    out: list[Trace] = []
    rows: list[tuple[float, Array, float, float]] = []
    path: list[Array] = []
    last = BallState(np.zeros(3), np.zeros(3))
    while not campaign.finished:
        run, c = campaign.current, campaign.controller
        if run is not None and c.plan is not None and run.k >= c.plan.release_index:
            pref = c.pan_ref
            assert pref is not None
            ref = float(pref.q[min(run.k, len(pref.q) - 1)])
            t = (run.k - c.plan.release_index) * c.dt
            rows.append((t, np.asarray(c.predicted_landing).copy(), campaign.rig.pan[0], ref))
            if campaign.rig.in_flight:
                path.append(campaign.rig.ball.p.copy())
                last = BallState(campaign.rig.ball.p.copy(), campaign.rig.ball.v.copy())
        result = campaign.step()
        if result is not None:
            ts = np.array([row[0] for row in rows], dtype=np.float64)
            landing = np.array([row[1] for row in rows], dtype=np.float64)
            pans = np.array([row[2] for row in rows], dtype=np.float64)
            refs = np.array([row[3] for row in rows], dtype=np.float64)
            g, drag = campaign.params.g, campaign.params.ball_drag
            _, beyond, _ = flight(last, 0.3, g, drag)
            true_path = np.vstack([np.array(path), beyond])  # (M, 3)
            gaps = landing[:, None, :] - true_path[None, :, :]
            error = np.asarray(np.linalg.norm(gaps, axis=2).min(axis=1), dtype=np.float64)
            out.append((ts, error, pans, refs, result.caught))
            rows, path = [], []
    return out


def draw(path: Path, throws: int, seed: int) -> None:
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for sensor, color, label in ((False, "C3", "encoders only"), (True, "C0", "ball tracker")):
        for i, (t, error, pan, ref, caught) in enumerate(
            traces(sensor=sensor, throws=throws, seed=seed)
        ):
            first = i == 0
            top.semilogy(
                t, np.maximum(error, 1e-4), color=color, lw=1.0, label=label if first else None
            )
            bottom.plot(t, pan, color=color, lw=1.0, label=f"pan, {label}" if first else None)
            bottom.plot(
                t, ref, color=color, lw=0.7, ls=":", label="its reference" if first else None
            )
            if not caught:
                top.plot(t[-1], max(error[-1], 1e-4), "x", color=color)
    top.axhline(0.0508, color="k", lw=0.8, ls="--", label="hoop radius 50.8 mm")
    top.set(
        ylabel="predicted landing from the ball's path [m]",
        title=f"forward throws, perturbations on, seed {seed}",
    )
    bottom.set(xlabel="time since the planned release [s]", ylabel="pan [rad]")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cellctl.bench.juggler_sensor_figure")
    parser.add_argument("--out", type=Path, default=Path("docs/images"))
    parser.add_argument("--throws", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "juggler-sensor.png"
    draw(path, args.throws, args.seed)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
