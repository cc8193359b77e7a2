"""Moving a plan's remaining motion onto a new end pose (the catch corrected in flight).

From sample `index` on, the reference is replaced by ruckig's time-optimal jerk-limited move from
the reference's own state there to rest at the new target, then held: continuous in position,
velocity and acceleration, so the servo sees no jolt.
"""

from __future__ import annotations

from cellctl.planning.juggler.plan import Reference, join
from cellctl.planning.juggler.smooth import sample, trajectory


def retarget(
    ref: Reference,
    index: int,
    target: float,
    *,
    dt: float,
    v_max: float,
    a_max: float,
    j_max: float,
) -> Reference:
    """`ref` up to `index`, then a move to rest at `target` [rad]; the same length (or longer,
    if the move needs it)."""
    start = (float(ref.q[index]), float(ref.v[index]), float(ref.a[index]))
    move = trajectory(
        start, (target, 0.0, 0.0), v_max=v_max, a_max=a_max, j_max=j_max, what="catch correction"
    )
    n = max(len(ref.q) - index, int(move.duration / dt) + 2)
    head = Reference(ref.q[:index], ref.v[:index], ref.a[:index])
    return join([head, sample([move], dt, n)])
