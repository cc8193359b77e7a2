"""The ink: where the pen tip actually went while it was down, in the palette frame P.

The tip comes from the *measured* joints through FK into B, then through the palette's pose at
the same stamp into P (X_BP = X_BW · X_WP, the plotter's true pose when the cell publishes it,
else the robot's estimate X_BP̂), so the ink stays drawn on the moving palette. Its distance to
the task's reference point of that stamp is the tip error, as the run report computes it.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from cellctl.geometry import Array, interpolate_pose, points_in_frames
from cellctl.robots import Arm

GAP_S = 0.05  # [s] pen-down samples further apart than this are not joined by ink


def pose_at(t: float, stamps: Sequence[float], poses: Sequence[Array]) -> Array | None:
    """The pose at `t` from time-ordered samples; held at either end; None without samples."""
    if not stamps:
        return None
    i = bisect.bisect_right(stamps, t)
    if i == 0:
        return poses[0]
    if i == len(stamps):
        return poses[-1]
    return interpolate_pose(t, stamps[i - 1], poses[i - 1], stamps[i], poses[i])


def tips_in_palette(arm: Arm, q: Array, X_BP: Array) -> Array:
    """p_P (N, 3) [m] of the tool point for joints q (N, 5) and palette poses X_BP (N, 4, 4)."""
    if len(q) == 0:
        return np.empty((0, 3))
    return points_in_frames(arm.fk(np.asarray(q, dtype=float))[:, :3, 3], X_BP)


class InkTrace:
    """A growing polyline in P: points (N, 3) [m], each flagged whether ink joins it to the
    point before. Appended to by one thread (the viewer's), read by the same."""

    def __init__(self) -> None:
        self._points = np.empty((1024, 3))
        self._joined = np.zeros(1024, dtype=bool)
        self._t = np.empty(1024)
        self._n = 0
        self.resets = 0  # incremented whenever points are taken away (scene must redraw)

    def __len__(self) -> int:
        return self._n

    @property
    def points(self) -> Array:
        return self._points[: self._n]

    @property
    def joined(self) -> NDArray[np.bool_]:
        return self._joined[: self._n]

    @property
    def stamps(self) -> Array:
        return self._t[: self._n]

    def append(self, t: Array, points: Array, joined: NDArray[np.bool_]) -> None:
        k = len(points)
        if self._n + k > len(self._points):
            size = max(2 * len(self._points), self._n + k)
            self._points = np.resize(self._points, (size, 3))
            self._joined = np.resize(self._joined, size)
            self._t = np.resize(self._t, size)
        self._points[self._n : self._n + k] = points
        self._joined[self._n : self._n + k] = joined
        self._t[self._n : self._n + k] = t
        self._n += k

    def truncate(self, n: int) -> None:
        """Keep the first `n` points."""
        if n < self._n:
            self._n = max(n, 0)
            self.resets += 1

    def clear(self) -> None:
        self.truncate(0)


def segments(points: Array, joined: NDArray[np.bool_]) -> Array:
    """(M, 2, 3) line segments joining each point flagged `joined` to the one before."""
    if len(points) < 2:
        return np.empty((0, 2, 3))
    keep = np.flatnonzero(joined[1:]) + 1
    return np.stack([points[keep - 1], points[keep]], axis=1)
