"""Pre-motion checks: can the arm follow the task wherever the palette goes?

Every sampled task point is carried into B under every sampled palette pose and solved by the
batched IK with the pen pointing straight down (`pitch_roll_target(p_B, 0, 0)`). The task and
the palette program are not synchronised, so every point is checked under every pose: a task
that passes is feasible at any phase of the palette's motion.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from cellctl.errors import CellctlError, UnreachableError, UnreachableReason
from cellctl.geometry import Array, pitch_roll_target
from cellctl.kinematics import BRANCHES
from cellctl.planning.palette_motion import PaletteMotion
from cellctl.robots import Arm
from cellctl.tasks._timing import TimedPath

PAIRS_PER_PASS = 200_000  # point × pose targets per ik_batch call: bounded memory (≈30 MB)


class TipSpeedError(CellctlError):
    """The tip would move faster in B than allowed (drawing speed plus the palette's motion)."""


class JointSpeedError(CellctlError):
    """Following the task on the moving palette would drive a joint past its rated speed."""


def palette_poses(X_BW: Array, motion: PaletteMotion, duration: float, n: int) -> Array:
    """(n, 4, 4) palette poses X_BP = X_BW·X_WP(t) at n times evenly over [0, duration] [s]."""
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    X_BW = np.asarray(X_BW, dtype=float)
    return np.stack([X_BW @ motion.X_WP(t) for t in np.linspace(0.0, duration, n)])


def check_times(path: TimedPath, samples: int) -> Array:
    """Times [s]: `samples` evenly spread, plus every segment boundary (the corners)."""
    bounds = [s.t0 for s in path.segments] + [path.duration]
    times: Array = np.union1d(np.linspace(0.0, path.duration, max(samples, 2)), bounds)
    return times


def pen_down_targets(p_B: Array) -> Array:
    """(N, 4, 4) tool targets for tips p_B (N, 3) [m], pen straight down: `pitch_roll_target(p_B,
    0, 0)` batched; its R = RotZ(θ1)·RotX(−90°)·RotX(−90°) = RotZ(θ1)·diag(1, −1, −1)."""
    n = len(p_B)
    rho = np.hypot(p_B[:, 0], p_B[:, 1])
    th = np.where(rho > 0.0, np.arctan2(p_B[:, 1], p_B[:, 0]), 0.0)
    c, s = np.cos(th), np.sin(th)
    X = np.zeros((n, 4, 4))
    X[:, 0, 0], X[:, 0, 1] = c, s
    X[:, 1, 0], X[:, 1, 1] = s, -c
    X[:, 2, 2] = -1.0
    X[:, :3, 3] = p_B
    X[:, 3, 3] = 1.0
    return X


def _where(path: TimedPath, t: float, p_P: Array, j: int, X_BP: Array) -> str:
    seg = path.segment_at(t)
    p_B = X_BP[:3, :3] @ p_P + X_BP[:3, 3]
    mm = np.round(p_P * 1e3, 2).tolist()
    mm_B = np.round(p_B * 1e3, 1).tolist()
    return (
        f"task {path.task.name!r}, stroke {seg.stroke} ({seg.name!r}, {seg.kind}) at "
        f"t = {t:.3f} s, p_P = {mm} mm, under palette pose {j} (tip at p_B = {mm_B} mm)"
    )


def _reason(arm: Arm, X_BT: Array, q: Array, margin: float) -> tuple[UnreachableReason, str]:
    """Why one target failed: the IK's own reason, else the joint that eats the margin."""
    try:
        arm.solve_ik(X_BT)
    except UnreachableError as e:
        return e.reason, e.detail
    lower, upper = arm.lower, arm.upper
    slack = np.minimum(q - lower, upper - q)  # (4, 5) [rad], NaN on invalid branches
    parts = []
    for b in np.flatnonzero(~np.isnan(q[:, 0])):
        j = int(np.nanargmin(slack[b]))
        parts.append(
            f"{BRANCHES[b]}: joint {j + 1} at {math.degrees(q[b, j]):.1f}°, "
            f"{math.degrees(slack[b, j]):.2f}° from its limit"
        )
    if not parts:  # the single-target IK accepts what the batch refused, right at a limit
        parts.append("the batched IK finds none within the limits")
    return UnreachableReason.JOINT_LIMITS, (
        f"no solution keeps the {math.degrees(margin):.1f}° margin inside every joint limit ("
        + "; ".join(parts)
        + ")"
    )


def check_task(
    arm: Arm,
    path: TimedPath,
    X_BP_poses: Sequence[Array] | Array,
    *,
    samples: int = 1000,
    joint_margin: float = math.radians(2.0),
    orientation_tol: float = 1e-6,
) -> None:
    """Raise UnreachableError before any motion if some task point, under some palette pose,
    has no IK solution at least `joint_margin` [rad] inside every joint limit, or if no single
    IK branch serves the whole task (the robot keeps the branch it starts on).

    `samples` times are spread over the path (plus every segment boundary); `X_BP_poses` are
    palette poses (4, 4) in B covering its whole motion range; `orientation_tol` [rad] bounds
    the tool orientation residual. The message names the stroke, time, point in P [mm] and pose.
    """
    poses = np.asarray(X_BP_poses, dtype=float)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or len(poses) == 0:
        raise ValueError(f"X_BP_poses must be a non-empty sequence of (4, 4), got {poses.shape}")
    times = check_times(path, samples)
    p_P, _, _ = path.sample_full(times)
    n = len(times)
    lower, upper = arm.lower + joint_margin, arm.upper - joint_margin
    # Which branches serve every (point, pose) so far, and the first failure in time order.
    serving = np.ones(len(BRANCHES), dtype=bool)
    first_bad: tuple[int, int] | None = None  # (time index, pose index)
    branch_first_miss = np.full((len(BRANCHES), 2), np.iinfo(np.int64).max, dtype=np.int64)
    per_pass = max(1, PAIRS_PER_PASS // n)
    for j0 in range(0, len(poses), per_pass):
        X = poses[j0 : j0 + per_pass]
        p_B = np.einsum("jab,nb->jna", X[:, :3, :3], p_P) + X[:, None, :3, 3]  # (m, n, 3)
        q, valid, residual = arm.ik_batch_residual(pen_down_targets(p_B.reshape(-1, 3)))
        with np.errstate(invalid="ignore"):  # NaN rows of invalid branches compare False
            inside = np.all((q >= lower) & (q <= upper), axis=2)
        good: NDArray[np.bool_] = valid & inside & (residual <= orientation_tol)[:, None]
        good = good.reshape(len(X), n, len(BRANCHES))
        any_good = good.any(axis=2)  # (m, n)
        if not any_good.all():
            jj, ii = np.nonzero(~any_good)
            k = int(np.lexsort((jj, ii))[0])
            cand = (int(ii[k]), int(jj[k]) + j0)
            if first_bad is None or cand < first_bad:
                first_bad = cand
        for b in range(len(BRANCHES)):
            miss = ~good[:, :, b]
            if miss.any():
                jj, ii = np.nonzero(miss)
                k = int(np.lexsort((jj, ii))[0])
                cand_b = (int(ii[k]), int(jj[k]) + j0)
                if cand_b < tuple(branch_first_miss[b]):
                    branch_first_miss[b] = cand_b
                serving[b] = False
    if first_bad is not None:
        i, j = first_bad
        p_B1 = poses[j, :3, :3] @ p_P[i] + poses[j, :3, 3]
        X_BT = pitch_roll_target(p_B1, 0.0, 0.0)
        q1, _, res1 = arm.ik_batch_residual(X_BT[None])
        if res1[0] > orientation_tol:
            reason = UnreachableReason.BEYOND_REACH  # no member for orientation: the nearest
            detail = f"the tool orientation is {math.degrees(res1[0]):.3f}° off the pen-down target"
        else:
            reason, detail = _reason(arm, X_BT, q1[0], joint_margin)
        where = _where(path, float(times[i]), p_P[i], j, poses[j])
        raise UnreachableError(reason, f"{where}: {detail}")
    if not serving.any():
        # Every point has a solution, but the robot would have to change branch on the way.
        best = max(range(len(BRANCHES)), key=lambda b: tuple(branch_first_miss[b].tolist()))
        i, j = (int(x) for x in branch_first_miss[best])
        where = _where(path, float(times[i]), p_P[i], j, poses[j])
        raise UnreachableError(
            UnreachableReason.JOINT_LIMITS,
            f"{where}: no single IK branch serves the whole task; the longest-lasting, "
            f"{BRANCHES[best]}, leaves its joint limits (less the margin) here",
        )


def check_tip_speed(
    path: TimedPath,
    X_BW: Array,
    motion: PaletteMotion,
    *,
    duration: float,
    max_speed: float,
    n: int = 200,
    samples: int = 1000,
) -> float:
    """The largest tip speed in B [m/s] (the palette's motion plus the drawing's), over every
    task point at every sampled palette time in [0, duration] [s]; raises TipSpeedError above
    `max_speed` [m/s]. The palette's velocity is a central difference of its program."""
    times = check_times(path, samples)
    p_P, v_P, _ = path.sample_full(times)
    h = 1e-4  # [s] far below the palette program's time scales (seconds)
    X_BW = np.asarray(X_BW, dtype=float)
    worst, where = 0.0, (0, 0)
    for j, t in enumerate(np.linspace(0.0, duration, n)):
        X = X_BW @ motion.X_WP(t)
        dX = (X_BW @ motion.X_WP(t + h) - X_BW @ motion.X_WP(t - h)) / (2.0 * h)
        v_B = p_P @ dX[:3, :3].T + dX[:3, 3] + v_P @ X[:3, :3].T  # (N, 3) [m/s]
        speed = np.linalg.norm(v_B, axis=1)
        i = int(np.argmax(speed))
        if speed[i] > worst:
            worst, where = float(speed[i]), (i, j)
    if worst > max_speed:
        i, j = where
        t_j = float(np.linspace(0.0, duration, n)[j])
        label = _where(path, float(times[i]), p_P[i], j, X_BW @ motion.X_WP(t_j))
        raise TipSpeedError(
            f"{label}: the tip would move at {worst * 1e3:.1f} mm/s in B, above the "
            f"{max_speed * 1e3:.1f} mm/s allowed (palette at t = {t_j:.3f} s)"
        )
    return worst


def check_joint_speeds(
    arm: Arm,
    path: TimedPath,
    X_BW: Array,
    motion: PaletteMotion,
    *,
    duration: float,
    n: int = 120,
    samples: int = 300,
) -> float:
    """The joint speed a task needs on the moving palette, as a share of the joints' rated
    speeds [-]; JointSpeedError above 1, naming the joint, the speeds and where.

    Every task point at every sampled palette time in [0, duration] [s], as `check_task`
    pairs them (the task may start at any time of the palette's program): q̇ is the central
    difference of the IK over ±0.1 ms of both motions. Each IK branch is judged on its own,
    and the best branch counts (the robot keeps one); a task fails only if every branch that
    reaches it all would drive some joint too fast. The ramps of ruckig's timing need more
    than the speed alone: this is a necessary condition, checked before any motion.
    """
    times = check_times(path, samples)
    p_P, v_P, _ = path.sample_full(times)
    h = 1e-4  # [s] far below the programs' time scales
    X_BW = np.asarray(X_BW, dtype=float)
    rated = np.array([j.max_velocity for j in arm.description.joints])
    worst = np.zeros(len(BRANCHES))  # per branch: the largest share of a rated speed ...
    at = [(0, 0, 0)] * len(BRANCHES)  # ... and where: (pose index, task time index, joint)
    reaches = np.ones(len(BRANCHES), dtype=bool)  # the branches that reach every pair
    pose_times = np.linspace(0.0, duration, n)
    for j, t in enumerate(pose_times):
        before, after = X_BW @ motion.X_WP(t - h), X_BW @ motion.X_WP(t + h)
        p0 = (p_P - h * v_P) @ before[:3, :3].T + before[:3, 3]
        p1 = (p_P + h * v_P) @ after[:3, :3].T + after[:3, 3]
        q0, ok0 = arm.ik_batch(pen_down_targets(p0))
        q1, ok1 = arm.ik_batch(pen_down_targets(p1))
        ok = np.asarray(ok0, dtype=bool) & np.asarray(ok1, dtype=bool)  # (N, branches)
        reaches &= ok.all(axis=0)
        with np.errstate(invalid="ignore"):  # NaN rows of branches that miss a target
            step = np.angle(np.exp(1j * (q1 - q0)))  # wrapped to ±π
            share = np.where(ok[..., None], np.abs(step) / (2.0 * h) / rated, 0.0)
        for b in range(len(BRANCHES)):
            i, joint = divmod(int(np.argmax(share[:, b])), share.shape[2])
            if share[i, b, joint] > worst[b]:
                worst[b], at[b] = float(share[i, b, joint]), (j, i, joint)
    candidates = np.flatnonzero(reaches)
    if len(candidates) == 0:
        return float(worst.min())  # check_task names what cannot be reached
    best = int(candidates[np.argmin(worst[candidates])])
    if worst[best] > 1.0:
        j, i, joint = at[best]
        t_j = float(pose_times[j])
        label = _where(path, float(times[i]), p_P[i], j, X_BW @ motion.X_WP(t_j))
        raise JointSpeedError(
            f"{label}: the {arm.description.joints[joint].name} joint would need "
            f"{worst[best] * rated[joint]:.3g} rad/s, {worst[best]:.2g} × its rated "
            f"{rated[joint]:.3g} rad/s, on the best of the IK branches (palette at "
            f"t = {t_j:.3f} s); slow the palette's motion or the task"
        )
    return float(worst[best])
