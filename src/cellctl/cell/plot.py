"""A picture of a run: the ink against the task in the palette frame, and the tip error in time.

Both come from the recording alone (`cellctl.cell.report.tip_trace`): the tip from the measured
joints through FK and the palette's true pose, so the ink is what the pen really laid down on
the moving palette.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cellctl.cell.report import TipTrace


def plot_runs(traces: dict[str, TipTrace], path: Path, title: str) -> None:
    """One row per phase (e.g. calibrated, uncorrected): the ink over the task path (the error
    magnified so it shows), and the error against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    magnify = 20.0
    fig, axes = plt.subplots(len(traces), 2, figsize=(11, 4.2 * len(traces)), squeeze=False)
    for row, (name, trace) in zip(axes, traces.items(), strict=True):
        ink, ref = 1e3 * trace.tip_P, 1e3 * trace.reference_P
        shown = ref + magnify * (ink - ref)
        e = trace.error_mm
        row[0].plot(ref[:, 0], ref[:, 1], color="0.7", lw=3, label="task")
        row[0].plot(shown[:, 0], shown[:, 1], color="C3", lw=0.8, label=f"ink, error ×{magnify:g}")
        row[0].set_aspect("equal")
        row[0].set_xlabel("x_P [mm]")
        row[0].set_ylabel("y_P [mm]")
        row[0].set_title(f"{name}: the ink in the palette frame")
        row[0].legend(loc="upper right", fontsize=8)
        t = trace.t - trace.t[0] if len(trace.t) else trace.t
        rms = float(np.sqrt(np.mean(e**2))) if len(e) else float("nan")
        row[1].plot(t, e, color="C0", lw=0.8)
        row[1].axhline(rms, color="C1", ls="--", label=f"RMS {rms:.3f} mm")
        row[1].set_xlabel("pen-down time [s]")
        row[1].set_ylabel("tip error [mm]")
        row[1].set_title(f"{name}: max {e.max() if len(e) else float('nan'):.3f} mm")
        row[1].legend(loc="upper right", fontsize=8)
        row[1].set_ylim(bottom=0)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
