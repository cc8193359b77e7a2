"""Runs taken from a cell recording: one joint's command and encoder streams as a Run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cellctl.errors import ConfigError
from cellctl.identify.runs import RATE_TOLERANCE, Run
from cellctl.recording import JOINTS_STREAM, read_messages, topics


def run_from_recording(path: str | Path, axis: str) -> Run:
    """`axis` is DEVICE.jN (N from 1): that joint's `tau` as the input, `q` as the coordinate."""
    device, _, joint = axis.partition(".")
    if not device or not joint.startswith("j") or not joint[1:].isdigit() or int(joint[1:]) < 1:
        raise ConfigError(f"--axis {axis!r}: expected DEVICE.jN, for example robot.j1")
    index = int(joint[1:]) - 1
    wanted = [t for t in topics(path) if t.endswith(f"/{device}/{JOINTS_STREAM}")]
    if not wanted:
        raise ConfigError(
            f"{path}: no {JOINTS_STREAM} stream of device {device!r}; "
            f"topics: {', '.join(topics(path))}"
        )
    t, u, q = [], [], []
    for m in read_messages(path, {wanted[0]}):
        joints = m.data.get("q") if isinstance(m.data, dict) else None
        if isinstance(joints, list) and index >= len(joints):
            raise ConfigError(
                f"--axis {axis!r}: {device} has {len(joints)} joints (j1 to j{len(joints)})"
            )
        try:
            t.append(float(m.data["stamp"]))
            u.append(float(m.data["tau"][index]))
            q.append(float(m.data["q"][index]))
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise ConfigError(
                f"{path}: {wanted[0]} at {m.stamp:.6f} s lacks joint {index + 1}: {exc!r}"
            ) from exc
    if len(t) < 10:
        raise ConfigError(f"{path}: {len(t)} samples of {axis}; a run needs at least 10")
    times = np.array(t)
    steps = np.diff(times)
    if np.any(steps <= 0) or np.ptp(steps) > RATE_TOLERANCE * np.mean(steps) * 10:
        raise ConfigError(
            f"{path}: {axis} is not sampled at a fixed rate "
            f"(Δt {steps.min():.6g}…{steps.max():.6g} s)"
        )
    return Run(f"{Path(path).stem}:{axis}", times, np.array(u), np.array(q))
