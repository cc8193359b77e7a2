"""Changing the palette's program while it moves: the new program runs from its own start, and
for `blend_s` after the change the pose is blended from where the old program would be to where
the new one is, so the plotter's servo is never asked to jump.

The weight is the quintic smootherstep, so position, velocity and acceleration all stay
continuous. The cubic smoothstep used before kept only the first two: its acceleration
stepped at both ends of the blend. A line drawn right after the switch (from the arc to
`still`) ended 1.1–1.6 mm off at most with it and 0.7–1.0 mm with the quintic (three runs each
of tests/cell/test_task_choice.py, the line sent as the blend began)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from cellctl.geometry import Array, interpolate_pose

BLEND_S = 2.0  # [s] from the old program to the new


class PoseProgram(Protocol):
    def X_WP(self, t: float) -> Array: ...


@dataclass(frozen=True)
class SwitchedMotion:
    """`before` until `at` [s], then `after` (run from its own t = 0) blended in over `blend_s`."""

    before: PoseProgram
    after: PoseProgram
    at: float
    blend_s: float = BLEND_S

    def X_WP(self, t: float) -> Array:
        if t <= self.at:
            return self.before.X_WP(t)
        new = self.after.X_WP(t - self.at)
        u = (t - self.at) / self.blend_s if self.blend_s > 0.0 else 1.0
        if u >= 1.0:
            return new
        s = u * u * u * (10.0 + u * (6.0 * u - 15.0))  # 10u³ − 15u⁴ + 6u⁵
        return interpolate_pose(s, 0.0, self.before.X_WP(t), 1.0, new)
