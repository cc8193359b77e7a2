"""Shared fixtures of the task tests: a task-file writer, the arm, the repository's tasks."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from cellctl.geometry import transform
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.robots import Arm, load_arm
from cellctl.tasks import Task, TimedPath, load_task, palette_poses

TASKS_DIR = Path(__file__).resolve().parents[2] / "cells" / "tasks"
X_BW = transform(np.eye(3), [0.38, 0.0, 0.05])  # [m] the seed cell's plotter frame in B


@pytest.fixture
def write_task(tmp_path: Path) -> Callable[[str], Path]:
    """Write TOML text to a task file in a fresh folder and return its path."""

    def write(text: str, name: str = "task.toml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write


@pytest.fixture
def load_text(write_task: Callable[[str], Path]) -> Callable[[str], Task]:
    """Parse TOML text as a task file."""
    return lambda text: load_task(write_task(text))


@pytest.fixture(scope="session")
def arm() -> Arm:
    return load_arm("crs-a255")


@pytest.fixture(scope="session")
def timed_tasks() -> dict[str, TimedPath]:
    """The repository's task files, timed once per session."""
    return {p.stem: load_task(p).timed() for p in sorted(TASKS_DIR.glob("*.toml"))}


def moving_palette(heading_deg: float) -> PaletteMotion:
    """±40 mm back and forth along `heading_deg`, turning ±15° meanwhile."""
    return PaletteMotion(
        kind="line",
        speed=0.05,
        extent=0.04,
        heading=math.radians(heading_deg),
        turn_rate=0.2,
        turn_amplitude=math.radians(15.0),
    )


def covering_poses(motion: PaletteMotion, n: int = 200) -> np.ndarray:
    """Poses over 60 s: both the translation (5.0 s period) and the turn (8.2 s) cover their
    extremes, together and apart."""
    return palette_poses(X_BW, motion, 60.0, n)
