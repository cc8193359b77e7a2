"""The pendulum rig's documentation figures, drawn from the campaign (`pendulum_campaign`):

- ``pendulum-swing-up-<method>.png``, one per swing-up law: cart position, pendulum angle, motor
  current and the active controller against time, from hanging rest at the left stop through the
  catch (marked) and the LQG's hold after it;
- ``pendulum-stabilisers.png``: the encoder's angle reading and the true angle over the final
  10 s of each stabiliser's hold (the window of the campaign's MSE), nominal and 50 g lighter.

    python -m cellctl.control.pendulum_plot docs/images

`record_traces` runs the trials and keeps every loop period; the plot functions only draw.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cellctl.control.pendulum_campaign import (
    STABILISER_METHODS,
    SWING_UP_METHODS,
    Campaign,
    CampaignSpec,
    Trial,
    case_name,
)
from cellctl.control.pendulum_common import wrap_angle
from cellctl.control.pendulum_rig import RigSample
from cellctl.dynamics.cart_pole import CartPoleParams

SWING_UP_HOLD_S = 10.0  # [s] of the stabiliser shown after each swing-up's catch
_TITLES = {
    "full_energy": "full energy",
    "pendulum_energy": "pendulum energy",
    "sign_based": "sign based",
    "pid": "PID",
    "lqg": "LQG",
    "smc": "SMC",
}


@dataclass
class TrialTrace:
    """One trial's loop periods, n values each (`array(name)`: an (n,) array), SI units."""

    kind: str  # "swing_up" or "stabilise"
    swing_up: str
    stabiliser: str
    case: str  # "nominal", "minus_50g" …
    tip_mass: float  # [kg]
    rail_length: float  # [m]
    t: list[float] = field(default_factory=list)  # [s] since the trial's start
    x: list[float] = field(default_factory=list)  # [m] true cart, 0 at the rail's centre
    theta: list[float] = field(default_factory=list)  # [rad] true, unwrapped (π hanging)
    theta_meas_wrapped: list[float] = field(default_factory=list)  # [rad] reading, θ_w
    current: list[float] = field(default_factory=list)  # [A] commanded
    mode: list[int] = field(default_factory=list)  # 0 off, 1 swing-up, 2 stabilise
    t_catch: float | None = None  # [s]
    result: dict[str, object] = field(default_factory=dict)  # the campaign's trial result

    def take(self, s: RigSample) -> None:
        self.t.append(s.t)
        self.x.append(s.truth.x)
        self.theta.append(s.truth.theta)
        self.theta_meas_wrapped.append(wrap_angle(s.theta_meas))
        self.current.append(s.out.current)
        self.mode.append(int(s.out.mode))

    def array(self, name: str) -> np.ndarray:
        return np.asarray(getattr(self, name), dtype=float)


def record_traces(spec: CampaignSpec, params: CartPoleParams | None = None) -> list[TrialTrace]:
    """Run the campaign of `spec` and keep each trial's every loop period."""
    traces: list[TrialTrace] = []
    trials: list[Trial] = []

    def on_sample(trial: Trial, s: RigSample) -> None:
        if not trials or trial is not trials[-1]:  # a new trial began
            trials.append(trial)
            traces.append(
                TrialTrace(
                    trial.kind,
                    trial.swing_up,
                    trial.stabiliser,
                    case_name(trial.tip_mass_change),
                    trial.rig.truth.tip_mass,
                    trial.rig.truth.rail_length,
                )
            )
        traces[-1].take(s)
        traces[-1].t_catch = trial.t_catch

    def on_trial(result: dict[str, object]) -> None:
        traces[-1].result = result

    campaign = Campaign(spec, params, on_trial=on_trial, on_sample=on_sample)
    while campaign.step() is not None:
        pass
    return traces


def _plt() -> Any:
    """pyplot on the Agg backend (imported here: `cellctl` starts without matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_swing_up(trace: TrialTrace, path: Path) -> None:
    """Cart, angle, current and controller against time, the catch marked."""
    plt = _plt()
    t = trace.array("t")
    fig, axes = plt.subplots(
        4, 1, figsize=(9, 8.5), sharex=True, gridspec_kw={"height_ratios": [2, 2.4, 2, 1]}
    )
    half = 0.5 * trace.rail_length
    ax = axes[0]
    ax.plot(t, trace.array("x") * 1e3, "C0", lw=1.0)
    for h in (-half, half):
        ax.axhline(h * 1e3, color="k", lw=1.2)
    ax.axhline(0.0, color="0.6", lw=0.6, ls=":")
    ax.set(ylabel="cart x [mm]\n(black: end stops)", ylim=(-half * 1.12e3, half * 1.12e3))

    ax = axes[1]
    theta = np.degrees(trace.array("theta"))
    ax.plot(t, theta, "C1", lw=1.0)
    lo, hi = min(float(theta.min()), 0.0) - 30.0, max(float(theta.max()), 180.0) + 30.0
    for guide in np.arange(180.0 * math.ceil(lo / 180.0), hi, 180.0):
        upright = round(guide / 180.0) % 2 == 0
        ax.axhline(guide, color="C2" if upright else "0.6", lw=0.7, ls="--" if upright else ":")
    ax.set(ylabel="θ from upright [deg]\n(dashed upright, dotted hanging)", ylim=(lo, hi))
    ax.set_yticks(np.arange(90.0 * math.ceil(lo / 90.0), hi, 90.0))

    ax = axes[2]
    ax.plot(t, trace.array("current"), "C3", lw=0.7)
    ax.axhline(11.0, color="0.5", lw=0.6, ls=":")
    ax.axhline(-12.0, color="0.5", lw=0.6, ls=":")
    ax.set(ylabel="commanded current [A]\n(dotted: amplifier +11/−12)")

    ax = axes[3]
    ax.step(t, trace.array("mode"), "k", where="post", lw=1.0)
    ax.set_yticks([0, 1, 2], ["off", "swing-up", _TITLES[trace.stabiliser]])
    ax.set(ylim=(-0.3, 2.3), xlabel="t [s] from hanging rest at the left stop")
    if trace.t_catch is not None:
        for a in axes:
            a.axvline(trace.t_catch, color="C2", lw=1.0)
        axes[0].annotate(
            f"catch {trace.t_catch:.2f} s",
            (trace.t_catch, -half * 0.8e3),
            xytext=(6, 0),
            textcoords="offset points",
            color="C2",
            fontsize=9,
        )
    fig.suptitle(
        f"{_TITLES[trace.swing_up]} swing-up, then {_TITLES[trace.stabiliser]} "
        f"(tip {trace.tip_mass * 1e3:.0f} g)"
    )
    fig.align_ylabels(axes)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_stabilisers(traces: Sequence[TrialTrace], path: Path, *, window_s: float = 10.0) -> None:
    """The angle reading and the true angle over the final `window_s` of each stabilise trial:
    a row per stabiliser, a column per tip-mass case."""
    plt = _plt()
    trials = [tr for tr in traces if tr.kind == "stabilise"]
    rows = [s for s in STABILISER_METHODS if any(tr.stabiliser == s for tr in trials)]
    cols = list(dict.fromkeys(tr.case for tr in trials))
    fig, axes = plt.subplots(
        len(rows),
        len(cols),
        figsize=(5.2 * len(cols), 2.5 * len(rows)),
        sharex=True,
        sharey=True,
        squeeze=False,
    )
    count = 1e3 * 2.0 * math.pi / 2000  # [mrad] one encoder count, for the guide lines
    for tr in trials:
        ax = axes[rows.index(tr.stabiliser), cols.index(tr.case)]
        t = tr.array("t")
        keep = t > t[-1] - window_s
        tw = t[keep] - t[-1]
        true = np.array([wrap_angle(v) for v in tr.array("theta")[keep]]) * 1e3
        ax.step(
            tw,
            tr.array("theta_meas_wrapped")[keep] * 1e3,
            "C0",
            where="post",
            lw=1.0,
            label="encoder reading",
        )
        ax.plot(tw, true, "C3", lw=0.8, label="true")
        for c in (-count, count):
            ax.axhline(c, color="0.6", lw=0.5, ls=":")
        r = tr.result
        mse, mse_true = r.get("mse_angle_rad"), r.get("mse_angle_rad_true")
        text = f"MSE reading {_fmt(mse)}, true {_fmt(mse_true)} rad²"
        if r.get("rail_contact"):
            text += ", RAIL CONTACT"
        ax.set_title(
            f"{_TITLES[tr.stabiliser]}, {tr.case.replace('_', ' ')} "
            f"({tr.tip_mass * 1e3:.0f} g)\n{text}",
            fontsize=9,
        )
    for ax in axes[:, 0]:
        ax.set_ylabel("θ_w [mrad]")
    for ax in axes[-1, :]:
        ax.set_xlabel("t [s] before the end of the hold")
    axes[0, 0].legend(fontsize=8, loc="upper left")
    fig.suptitle("The stabilisers' final 10 s (dotted: ±1 encoder count, 3.14 mrad)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _fmt(value: object) -> str:
    return "—" if not isinstance(value, float) else f"{value:.3g}"


def write_figures(out_dir: Path) -> list[Path]:
    """Every figure of docs/pendulum.md into `out_dir`; the paths written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for method in SWING_UP_METHODS:
        spec = CampaignSpec(
            swing_ups=(),
            stabilisers=("lqg",),
            tip_mass_changes=(0.0,),
            hold_s=SWING_UP_HOLD_S,
            stabiliser_swing_up=method,
        )
        (trace,) = record_traces(spec)
        path = out_dir / f"pendulum-swing-up-{method}.png"
        plot_swing_up(trace, path)
        written.append(path)
    traces = record_traces(CampaignSpec(swing_ups=(), tip_mass_changes=(0.0, -0.050)))
    path = out_dir / "pendulum-stabilisers.png"
    plot_stabilisers(traces, path)
    written.append(path)
    return written


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m cellctl.control.pendulum_plot")
    parser.add_argument("out_dir", type=Path, help="where the PNGs go (docs/images)")
    args = parser.parse_args(argv)
    for path in write_figures(args.out_dir):
        print(path)


if __name__ == "__main__":  # pragma: no cover
    main()
