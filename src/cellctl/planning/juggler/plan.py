"""A throw plan: pan and tilt references sampled at the servo period, with its landmarks.

Both planners (piecewise.py, the report's constant-acceleration pieces; smooth.py, the ruckig
jerk-limited version) produce this, and the feasibility check and the servo read only this.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from cellctl.geometry import Array
from cellctl.planning.juggler.release import ThrowGoal


class Phase(NamedTuple):
    name: str  # lower, recoil, accelerate, decelerate, return, wait, pan
    start: float  # [s] from the plan's start
    end: float  # [s]


class Reference(NamedTuple):
    """One axis's reference, (N,) arrays at t = k·dt."""

    q: Array  # [rad]
    v: Array  # [rad/s]
    a: Array  # [rad/s²]


@dataclass(frozen=True)
class ThrowPlan:
    """Everything the rig must do for one throw, from the arm at rest holding the ball."""

    goal: ThrowGoal
    dt: float  # [s] sampling
    tilt: Reference
    pan: Reference
    release_index: int  # the sample at which the ball is meant to leave
    phases: tuple[Phase, ...]
    method: str  # "piecewise" or "ruckig"

    @property
    def n(self) -> int:
        return len(self.tilt.q)

    @property
    def duration(self) -> float:
        """[s] to the plan's last sample."""
        return (self.n - 1) * self.dt

    @property
    def release_time(self) -> float:
        return self.release_index * self.dt

    @property
    def catch_time(self) -> float:
        """[s] when the ball is predicted back at the cradle."""
        return self.release_time + self.goal.flight_time

    def times(self) -> Array:
        return np.arange(self.n, dtype=np.float64) * self.dt


def hold(q: float, n: int) -> Reference:
    """A reference standing still at q for n samples."""
    return Reference(np.full(n, q), np.zeros(n), np.zeros(n))


def join(parts: list[Reference]) -> Reference:
    """The references one after another."""
    return Reference(
        *(
            np.asarray(np.concatenate([getattr(p, f) for p in parts]), dtype=np.float64)
            for f in Reference._fields
        )
    )


def pad(ref: Reference, n: int) -> Reference:
    """`ref` continued at rest on its last position to n samples."""
    extra = n - len(ref.q)
    if extra <= 0:
        return Reference(ref.q[:n], ref.v[:n], ref.a[:n])
    return join([ref, hold(float(ref.q[-1]), extra)])
