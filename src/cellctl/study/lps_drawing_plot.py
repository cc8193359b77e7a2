"""The LPS drawing study's figure: the ink of both runs against the path, the tip error over
time, the Jacobian estimate's error, and the pen force."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cellctl.study.lps_drawing import Series


def plot_lps_drawing(
    traces: Mapping[str, Mapping[str, Series]], report: Mapping[str, Any], path: Path
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model, sensor = traces["model"], traces["sensor"]
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    ax = axes[0, 0]
    for run, name, colour in ((model, "model-based", "C3"), (sensor, "sensor-based", "C0")):
        down = run["pen_down"] & (run["force"] > 0.0)
        ax.plot(
            run["tip_P"][down, 0] * 1e3, run["tip_P"][down, 1] * 1e3, colour, lw=0.8, label=name
        )
    ax.plot(sensor["path_P"][:, 0] * 1e3, sensor["path_P"][:, 1] * 1e3, "k--", lw=0.6, label="path")
    ax.set(xlabel="x_P [mm]", ylabel="y_P [mm]", title="ink in the palette frame", aspect="equal")
    ax.legend(loc="upper right", fontsize=8)

    ax = axes[0, 1]
    for run, name, colour, key in (
        (model, "model-based", "C3", "model_based_rms_mm"),
        (sensor, "sensor-based", "C0", "sensor_based_rms_mm"),
    ):
        e = np.linalg.norm((run["tip_P"] - run["path_P"])[:, :2], axis=1) * 1e3
        e[~run["pen_down"]] = np.nan
        ax.plot(run["t"], e, colour, lw=0.7, label=f"{name}: {report[key]:.3f} mm RMS")
    ax.set(xlabel="t [s]", ylabel="in-plane |tip − path| [mm]", title="tip error (pen down)")
    ax.set_yscale("log")
    ax.legend(fontsize=8)

    ax = axes[1, 0]
    ax.plot(sensor["jacobian_t"], 100 * sensor["jacobian_error"], "C2", lw=0.8)
    ax.axhline(5.0, color="0.5", ls=":", label="5 % target")
    ax.axvline(1.0, color="0.7", ls="--", lw=0.8, label="end of exploration")
    ax.set(
        xlabel="t [s]",
        ylabel="‖Ĵ − J_true‖_F / ‖J_true‖_F [%]",
        title=f"Jacobian estimate ({report['estimator']}) against the true arm",
    )
    ax.set_yscale("log")
    ax.legend(fontsize=8)

    ax = axes[1, 1]
    f_star = report["force_setpoint_n"]
    ax.plot(model["t"], model["force"], "C3", lw=0.7, label="model-based")
    ax.plot(sensor["t"], sensor["force"], "C0", lw=0.7, label="sensor-based")
    ax.axhline(f_star, color="k", ls="--", lw=0.6, label=f"setpoint {f_star:g} N")
    ax.set(xlabel="t [s]", ylabel="normal force [N]", title="pen force on the palette")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
