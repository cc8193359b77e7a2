"""The study's figure: step responses, the table beside the paper's, the two dither maps."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from cellctl.geometry import Array
from cellctl.study.friction_study import CONTROLLERS, PAPER_TABLE, StudyResult

COLORS = ("#444444", "#1f77b4", "#d62728", "#2ca02c")


def plot_study(result: StudyResult, path: str | Path) -> Path:
    """Write the figure (PNG) to `path` and return it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    rig, rep = result.rig, result.report
    fig, axes = plt.subplots(2, 2, figsize=(13.0, 9.5))
    (ax_step, ax_bar), (ax_map, ax_ideal) = axes

    r = result.responses
    step_deg = math.degrees(rig.step)
    for i, (name, color) in enumerate(zip(CONTROLLERS, COLORS, strict=True)):
        ax_step.plot(r.t, np.degrees(r.q[:, i]), color=color, lw=1.2, label=name)
    ax_step.axhline(step_deg, color="k", lw=0.6, ls=":")
    ax_step.set_xlabel("time [s]")
    ax_step.set_ylabel("position [deg]")
    a, f = rig.hand_dither
    ax_step.set_title(
        f"(a) {rig.name}: {step_deg:g}° step, Kp {rig.kp:.4g}, Kd {rig.kd:.4g}; "
        f"hand dither {a:.3g} N·m at {f:g} Hz",
        fontsize=9,
    )
    ax_step.legend(fontsize=7, loc="center right", framealpha=0.9)
    # The steady state at the scale of the error: the last half second, |q_ref − q| in %.
    inset = ax_step.inset_axes((0.40, 0.07, 0.57, 0.28))
    tail = r.t >= r.t[-1] / 2.0
    for i, color in enumerate(COLORS):
        err = 100.0 * np.abs(rig.step - r.q[tail, i]) / abs(rig.step)
        inset.plot(r.t[tail], np.maximum(err, 1e-5), color=color, lw=0.9)
    inset.set_yscale("log")
    inset.set_title("|error| [% of the step], second half", fontsize=7)
    inset.tick_params(labelsize=7)

    tables = rep["tables"]
    series = [
        ("bench", "bench, hand choices"),
        ("ideal_amplifier", "ideal amplifier"),
        ("tuned", "tuned + identified"),
    ]
    x = np.arange(len(CONTROLLERS))
    width = 0.2
    for k, (key, label) in enumerate(series):
        vals = [row["error_median_pct"] for row in tables[key]["rows"]]
        ax_bar.bar(x + (k - 1.5) * width, vals, width, label=label)
    ax_bar.bar(
        x + 1.5 * width,
        [PAPER_TABLE[c][0] for c in CONTROLLERS],
        width,
        color="k",
        label="paper, Table 1",
    )
    ax_bar.set_yscale("log")
    ax_bar.set_xticks(x, CONTROLLERS, fontsize=8)
    ax_bar.set_ylabel("steady-state error [%]")
    ax_bar.set_title(
        "(b) the four-way table (median over dither phases) and the paper's", fontsize=9
    )
    ax_bar.legend(fontsize=7, loc="lower left")

    g = result.grid
    vmin = max(float(min(result.map_pct.min(), result.map_ideal_pct.min())), 1e-4)
    vmax = float(max(result.map_pct.max(), result.map_ideal_pct.max()))
    norm = LogNorm(vmin=vmin, vmax=vmax)
    choice = result.tuning.choice
    for ax, data, title in (
        (
            ax_map,
            result.map_pct,
            f"(c) bench: {rig.amplifier.bandwidth_hz:g} Hz amplifier (order {rig.amplifier.order})",
        ),
        (ax_ideal, result.map_ideal_pct, "(d) amplifier ideal (the paper's simulation)"),
    ):
        mesh = ax.pcolormesh(
            g.frequencies_hz,
            g.amplitudes,
            np.maximum(data, vmin),
            norm=norm,
            shading="nearest",
            cmap="viridis_r",
        )
        ax.set_xscale("log")
        ax.set_xlabel("dither frequency [Hz]")
        ax.set_ylabel("dither amplitude [N·m]")
        ax.set_title(title, fontsize=9)
        ax.axhline(rig.breakaway, color="w", lw=0.8, ls="--")
        ax.axvline(0.5 / rig.dt, color="w", lw=0.8, ls=":")
        ax.text(0.5 / rig.dt, g.amplitudes[-1], " Nyquist", color="w", fontsize=7, va="top")
        ax.plot(*rig.hand_dither[::-1], "wx", ms=9, mew=2, label="paper's hand choice")
        ax.plot(
            choice.frequency_hz,
            choice.amplitude,
            "*",
            color="orange",
            ms=12,
            label="tuner's choice",
        )
        fig.colorbar(mesh, ax=ax, label="steady-state error [%]")
    _bandwidth_marks(ax_map, result)
    ax_map.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _bandwidth_marks(ax: Any, result: StudyResult) -> None:
    """The −3 dB line and the amplitude that delivers the breakaway through the amplifier."""
    rig, g = result.rig, result.grid
    f: Array = np.geomspace(g.frequencies_hz[0], g.frequencies_hz[-1], 200)
    needed = rig.breakaway / rig.amplifier.response(f)
    inside = needed <= g.amplitudes[-1]
    ax.axvline(rig.amplifier.bandwidth_hz, color="r", lw=0.8, ls="--")
    ax.plot(f[inside], needed[inside], color="r", lw=1.0, label="breakaway / |H(f)|")
