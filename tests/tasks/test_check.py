"""Pre-motion checks: the repository's tasks pass on the seed cell's moving palette; tasks the
arm cannot follow are refused before any motion, naming the point and the reason."""

from __future__ import annotations

import dataclasses
import math
import re
import time
from collections.abc import Callable

import numpy as np
import pytest

from cellctl.errors import UnreachableError, UnreachableReason
from cellctl.geometry import pitch_roll_target, transform
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.robots import Arm
from cellctl.tasks import (
    JointSpeedError,
    Task,
    TimedPath,
    TipSpeedError,
    check_joint_speeds,
    check_task,
    check_tip_speed,
    palette_poses,
    pen_down_targets,
)

from .conftest import X_BW, covering_poses, moving_palette

STILL = PaletteMotion(kind="still")


def test_batched_targets_are_pitch_roll_targets() -> None:
    rng = np.random.default_rng(1)
    p = np.vstack([rng.uniform(-0.5, 0.5, (50, 3)), [[0.0, 0.0, 0.3]]])  # one on the waist axis
    np.testing.assert_allclose(
        pen_down_targets(p), [pitch_roll_target(x, 0.0, 0.0) for x in p], atol=1e-15
    )


def test_palette_poses() -> None:
    motion = moving_palette(90.0)
    poses = palette_poses(X_BW, motion, 10.0, 11)
    assert poses.shape == (11, 4, 4)
    np.testing.assert_allclose(poses[3], X_BW @ motion.X_WP(3.0))
    with pytest.raises(ValueError, match="at least 1"):
        palette_poses(X_BW, motion, 1.0, 0)


@pytest.mark.parametrize("name", ["ellipse", "square", "logo"])
def test_repository_tasks_pass_on_the_moving_palette(
    arm: Arm, timed_tasks: dict[str, TimedPath], name: str
) -> None:
    # The palette 0.38 m in front, moving ±40 mm across the arm (along y) turning ±15°.
    poses = covering_poses(moving_palette(90.0))
    start = time.perf_counter()
    check_task(arm, timed_tasks[name], poses)
    elapsed = time.perf_counter() - start
    print(f"check_task({name}) under {len(poses)} poses: {elapsed:.3f} s")
    assert elapsed < 3.0  # ≈0.2 s measured for ≈1000 points × 200 poses


def _refusal(arm: Arm, path: TimedPath, poses: np.ndarray, **kwargs: float) -> UnreachableError:
    with pytest.raises(UnreachableError) as info:
        check_task(arm, path, poses, **kwargs)
    return info.value


def _p_P(message: str) -> np.ndarray:
    m = re.search(r"p_P = \[([-\d.]+), ([-\d.]+), ([-\d.]+)\] mm", message)
    assert m is not None, message
    return np.array([float(g) for g in m.groups()])


def test_out_of_reach_task_is_refused_naming_the_point(
    arm: Arm, timed_tasks: dict[str, TimedPath]
) -> None:
    path = timed_tasks["out-of-reach"]
    err = _refusal(arm, path, covering_poses(moving_palette(90.0)))
    message = str(err)
    assert "task 'out-of-reach', stroke 0 ('too far', draw) at t = " in message, message
    assert "under palette pose" in message
    # The first point refused is where the line leaves the arm's envelope, not its far end.
    x = _p_P(message)[0]
    assert 20.0 < x < 120.0, message
    # On a palette standing still, with no margin, the envelope's edge is exact: the pen-down
    # tip at z_B = 50 mm is reachable out to ρ = 456.5 mm (shoulder at its horizontal limit).
    edge = _refusal(arm, path, X_BW[None], joint_margin=0.0)
    assert edge.reason is UnreachableReason.JOINT_LIMITS
    assert _p_P(str(edge))[0] == pytest.approx(456.5 - 380.0, abs=1.0)
    t = float(re.search(r"t = ([\d.]+) s", str(edge)).group(1))  # type: ignore[union-attr]
    np.testing.assert_allclose(path.at(t).p_P[0] * 1e3, _p_P(str(edge))[0], atol=0.1)  # t to 1 ms


def test_reasons_come_from_the_ik(arm: Arm, timed_tasks: dict[str, TimedPath]) -> None:
    path = timed_tasks["ellipse"]
    far = transform(np.eye(3), [0.9, 0.0, 0.05])
    assert _refusal(arm, path, far[None]).reason is UnreachableReason.BEYOND_REACH
    on_base = transform(np.eye(3), [0.0, 0.0, 0.05])
    err = _refusal(arm, path, on_base[None])
    assert err.reason is UnreachableReason.INSIDE_BASE_COLUMN
    assert "inside the base column" in str(err)


def test_joint_margin(arm: Arm, load_text: Callable[[str], Task]) -> None:
    # A short line ending at ρ = 455 mm, where the shoulder is 0.5° from its limit.
    path = load_text('[[stroke]]\ntype = "line"\nfrom = [40, 0]\nto = [75, 0]\n').timed()
    check_task(arm, path, X_BW[None], joint_margin=math.radians(0.2))
    err = _refusal(arm, path, X_BW[None], joint_margin=math.radians(2.0))
    assert err.reason is UnreachableReason.JOINT_LIMITS
    assert "no solution keeps the 2.0° margin inside every joint limit" in str(err)
    assert "joint 2" in str(err)


def test_the_seed_ellipse_moving_along_x_leaves_the_envelope(
    arm: Arm, timed_tasks: dict[str, TimedPath]
) -> None:
    # Along x the ellipse's far end reaches 0.38 + 0.05 + 0.04 = 0.47 m > 0.4565 m: refused.
    err = _refusal(arm, timed_tasks["ellipse"], covering_poses(moving_palette(0.0)))
    assert _p_P(str(err))[0] > 20.0, str(err)


def test_a_task_needing_two_ik_branches_is_refused(
    arm: Arm, load_text: Callable[[str], Task]
) -> None:
    # Half a circle about the waist axis: the front branch ends at the waist's 175° limit and
    # the back branch starts near 90°, so every point is reachable but no one branch serves all.
    path = load_text(
        '[[stroke]]\ntype = "arc"\nradius = 300\nstart_angle = 0\nend_angle = 180\n'
    ).timed()
    X = transform(np.eye(3), [0.0, 0.0, 0.05])
    # No margin: the back branch holds the roll at exactly ±180°, its limit, which a margin
    # (rightly: round-off would flip it by a full turn) refuses point by point instead.
    err = _refusal(arm, path, X[None], joint_margin=0.0)
    assert "no single IK branch serves the whole task" in str(err)
    assert "front/elbow+" in str(err)


def test_tip_speed(timed_tasks: dict[str, TimedPath]) -> None:
    path = timed_tasks["ellipse"]
    assert check_tip_speed(path, X_BW, STILL, duration=1.0, max_speed=1.0) == pytest.approx(
        0.064, rel=1e-3
    )
    motion = moving_palette(90.0)
    worst = check_tip_speed(path, X_BW, motion, duration=60.0, max_speed=1.0, n=400)
    # the palette adds up to 50 mm/s of translation plus 0.2 rad/s × ≈50 mm of turning
    assert 0.064 + 0.05 - 0.005 < worst < 0.064 + 0.05 + 0.2 * 0.0585
    with pytest.raises(TipSpeedError, match=r"task 'ellipse', stroke 0 .*above the 100\.0 mm/s"):
        check_tip_speed(path, X_BW, motion, duration=60.0, max_speed=0.1, n=400)


def test_joint_speeds(arm: Arm, timed_tasks: dict[str, TimedPath]) -> None:
    """The ellipse on a still palette needs a small share of the rated joint speeds; on the
    moving palette more; turning at 500 rad/s (a typo of 0.5) is refused before any motion,
    naming the joint and the speeds. Before, that cell passed the pre-motion check and the
    robot stopped on "unreachable" mid-run."""
    path = timed_tasks["ellipse"]
    still = check_joint_speeds(arm, path, X_BW, STILL, duration=1.0, n=4)
    moving = check_joint_speeds(arm, path, X_BW, moving_palette(90.0), duration=60.0)
    assert 0.0 < still < moving < 0.5
    # Against the IK followed along the timed path itself, every millisecond, one branch
    # kept (what the robot does on a still palette): the same worst share.
    times = np.arange(0.0, path.duration, 1e-3)
    p_B = path.sample_full(times)[0] @ X_BW[:3, :3].T + X_BW[:3, 3]
    q, q_last = [], None
    for target in pen_down_targets(p_B):
        q_last = arm.ik(target, q_last)[0]
        q.append(q_last)
    rated = np.array([j.max_velocity for j in arm.description.joints])
    followed = float(np.max(np.abs(np.diff(np.array(q), axis=0)) / 1e-3 / rated))
    assert still == pytest.approx(followed, rel=0.05)
    spinning = dataclasses.replace(moving_palette(90.0), turn_rate=500.0)
    with pytest.raises(JointSpeedError, match=r"task 'ellipse', stroke \d+ .* joint would need"):
        check_joint_speeds(arm, path, X_BW, spinning, duration=60.0)
