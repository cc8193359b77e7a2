"""The check before any motion: a task that would leave the reachable space, or need a joint
faster than its rated speed, under any palette pose of the plotter's program is refused,
naming the stroke, the point and the reason — for the cell's own task before a run
(`check_before_motion`), and for an operator's choice of task or program while it runs
(`cell.choices`)."""

from __future__ import annotations

import time
from typing import Any

from cellctl.cell.config import CellFile
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.robots import load_arm
from cellctl.tasks import TimedPath, check_joint_speeds, check_task, load_task, palette_poses

CHECK_POSES = 240  # palette poses sampled over its motion for the pre-motion check


def check_path(cell: CellFile, path: TimedPath, motion: PaletteMotion | None = None) -> float:
    """Refuse a task that would leave the reachable space under any palette pose of the
    plotter's program (the cell's, or `motion`), or drive a joint past its rated speed there;
    UnreachableError or JointSpeedError names the point and the reason. Returns the joint
    speed the task needs, as a share of the rated speeds [-]."""
    arm = load_arm(cell.robot)
    span = max(path.duration + 15.0, 60.0)  # the approach and a margin: the palette keeps moving
    program = motion if motion is not None else cell.motion
    check_task(arm, path, palette_poses(cell.X_BW, program, span, CHECK_POSES))
    return check_joint_speeds(arm, path, cell.X_BW, program, duration=span)


def check_before_motion(cell: CellFile) -> dict[str, Any]:
    """`check_path` on the cell's task, with what the report says of it."""
    path = load_task(cell.task).timed()
    started = time.perf_counter()
    joint_speed = check_path(cell, path)
    return {
        "task": str(cell.task),
        "task_duration_s": path.duration,
        "checked_poses": CHECK_POSES,
        "joint_speed_share": joint_speed,
        "check_seconds": time.perf_counter() - started,
    }
