"""The rig frame W and where the cradle is for a pan/tilt pose.

Frame W: origin where the pan axis meets the height of the tilt axis; z up (the pan axis); x the
arm's horizontal direction at pan = 0; y completes a right-handed frame. The tilt axis is
horizontal, along y at pan = 0, and the arm swings in the plane y = e (the pan offset, §7 of the
report: the arm was not centred on the pan axis). With r the throwing radius, tilt θ (0 hanging,
π/2 horizontal) and pan φ:

    p_W(φ, θ) = Rz(φ) · (r·sin θ, e, −r·cos θ)          the cradle's centre
    n_W(φ, θ) = Rz(φ) · (cos θ, 0, sin θ)               the cradle's opening (its normal)

The cradle faces the direction of increasing tilt, so it opens upward at horizontal and a rising
arm pushes the ball along n. Every reachable cradle point lies on the sphere |p| = √(r² + e²)
at a horizontal distance ≥ e from the pan axis, which is what `pose_for_point` inverts.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cellctl.geometry import Array


class CradleState(NamedTuple):
    """The cradle's centre, velocity and opening in W."""

    p: Array  # (3,) [m]
    v: Array  # (3,) [m/s]
    n: Array  # (3,) unit normal of the hoop, pointing out of the pouch


class ArmGeometry(NamedTuple):
    """The arm's dimensions [m]."""

    radius: float  # throwing radius r: tilt axis to the cradle's centre
    offset: float  # e: the arm's plane off the pan axis

    @property
    def sphere_radius(self) -> float:
        """[m] √(r² + e²): the distance of every cradle position from the origin of W."""
        return math.hypot(self.radius, self.offset)

    def cradle(
        self, pan: float, tilt: float, pan_v: float = 0.0, tilt_v: float = 0.0
    ) -> CradleState:
        """The cradle at pan, tilt [rad] moving at pan_v, tilt_v [rad/s]."""
        r, e = self.radius, self.offset
        cp, sp = math.cos(pan), math.sin(pan)
        ct, st = math.cos(tilt), math.sin(tilt)
        local = (r * st, e, -r * ct)  # in the pan frame
        p = np.array([cp * local[0] - sp * local[1], sp * local[0] + cp * local[1], local[2]])
        # d/dt local = tilt_v·(r cos θ, 0, r sin θ); the pan turns it all about z.
        dl = (r * ct * tilt_v, 0.0, r * st * tilt_v)
        v = np.array(
            [
                cp * dl[0] - sp * dl[1] - pan_v * p[1],
                sp * dl[0] + cp * dl[1] + pan_v * p[0],
                dl[2],
            ]
        )
        n = np.array([cp * ct, sp * ct, st])
        return CradleState(p, v, n)

    def pose_for_point(self, point: Array) -> tuple[float, float]:
        """(pan, tilt) [rad] putting the cradle's centre at `point` (3,) [m] in W.

        The point is first carried radially onto the reachable sphere (a point off it has no
        exact pose; the nearest in direction is the best the arm can do). Tilt in [0, π] from the
        height, pan from the horizontal bearing less the offset's angle atan2(e, r·sin θ).
        """
        r, e = self.radius, self.offset
        x, y, z = (float(c) for c in point)
        norm = math.sqrt(x * x + y * y + z * z)
        if norm > 0.0:
            s = self.sphere_radius / norm
            x, y, z = x * s, y * s, z * s
        tilt = math.acos(max(-1.0, min(1.0, -z / r)))
        pan = math.atan2(y, x) - math.atan2(e, r * math.sin(tilt))
        return wrap_angle(pan), tilt


def wrap_angle(a: float) -> float:
    """`a` [rad] wrapped into (−π, π]."""
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w
