"""The sensor-based run's guard: when the tool sensors stop making sense, stop, lift and hold.

The hybrid servo trusts its sensors: a tip LPS that reports noise, or one whose samples arrive
late, steers the pen wherever it says the path is, and the force loop presses as hard as it
takes to read the set-point. Without a guard a 5 mm-noisy LPS pressed the pen at 17 N (against
1 N) and a 20 mm-noisy one dragged it 135 mm off the path while pressing. At every LPS sample
after the exploration the guard checks three things against `GuardSpec`'s limits:

- the measured contact force, past `max_force` [N];
- the innovation: the measured tip p_S against its prediction from the previous sample,
  p_S,prev + Ĵ·(q − q_prev), past `max_innovation` [m] (a sensor that jumps, or a Jacobian
  that no longer describes the arm). Ĵ is the estimate from *before* the sample: one that has
  folded the sample in already explains part of a jump in it;
- the in-plane distance from the path while the pen is meant to be down, past
  `max_path_error` [m] (a sensor that is consistent but late or wrong).

The first to trip stops the outer loop for good. The rig's safe state is the pen off the paper
and the arm still: `Retreat` lifts the tip straight up in the robot's base frame (the plotter's
table is level in B) by `lift` [m] at `lift_speed` [m/s] on the *model's* Jacobian, which needs
no sensor, and then holds the joints where they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from cellctl.errors import ConfigError
from cellctl.geometry import Array


@dataclass(frozen=True)
class GuardSpec:
    """The limits past which the sensor-based run stops; SI."""

    max_force: float = 3.0  # [N] measured contact force (the set-point is 1 N; the run peaks 1.2)
    max_innovation: float = 0.002  # [m] |p_S − predicted p_S| between two LPS samples (the
    # committed run's largest is about 0.1 mm: the noise of two samples and the Jacobian's error)
    max_path_error: float = 0.002  # [m] in-plane |path − tip| while pressing (largest 0.2 mm)
    lift: float = 0.01  # [m] how far the stop lifts the pen
    lift_speed: float = 0.02  # [m/s]

    def __post_init__(self) -> None:
        for name in ("max_force", "max_innovation", "max_path_error", "lift", "lift_speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"guard {name}: must be finite and > 0, got {value}")


class Trip(NamedTuple):
    t: float  # [s] the stamp of the LPS sample that tripped the guard
    reason: str  # which limit, by how much


class GuardInput(NamedTuple):
    """What the guard sees at one LPS sample."""

    t: float  # [s] the sample's stamp
    q: Array  # (5,) [rad] the encoders at the stamp
    p_S: Array  # (3,) [m] the measured tip in S
    J_S: Array  # (3, 5) [m/rad] the Jacobian estimated before this sample (not fed it yet)
    e_P: Array  # (3,) [m] path − tip in P, as measured
    force: float  # [N] the measured contact force
    pressing: bool  # the pen is meant to be on the paper


class Guard:
    """Checks each LPS sample; remembers the first trip."""

    def __init__(self, spec: GuardSpec) -> None:
        self.spec = spec
        self.trip: Trip | None = None
        self._last: tuple[Array, Array] | None = None  # (q, p_S) of the previous sample

    def check(self, inp: GuardInput) -> Trip | None:
        """The trip this sample causes, or None (and None after the first trip)."""
        s = self.spec
        t, q, p_S, J_S, e_P, force, pressing = inp
        last, self._last = self._last, (q, p_S)
        reason = None
        if force > s.max_force:
            reason = f"contact force {force:.2f} N past the {s.max_force:g} N limit"
        elif last is not None:
            innovation = float(np.linalg.norm(p_S - (last[1] + J_S @ (q - last[0]))))
            if innovation > s.max_innovation:
                reason = (
                    f"LPS innovation {1e3 * innovation:.2f} mm past the "
                    f"{1e3 * s.max_innovation:g} mm limit (the tip sensor jumped, or the "
                    "Jacobian no longer fits the arm)"
                )
        if reason is None and pressing:
            off = float(np.linalg.norm(e_P[:2]))
            if off > s.max_path_error:
                reason = (
                    f"tool {1e3 * off:.2f} mm off the path while pressing, past the "
                    f"{1e3 * s.max_path_error:g} mm limit"
                )
        if reason is not None and self.trip is None:
            self.trip = Trip(t, reason)
            return self.trip
        return None


class Retreat:
    """The safe stop's joint reference: lift along +z_B on the model's Jacobian, then hold."""

    def __init__(self, q_from: Array, J_model_B: Array, t0: float, spec: GuardSpec) -> None:
        """q_from (5,) [rad] where the stop starts, J_model_B (3, 5) [m/rad] the model's tip
        Jacobian in B there, t0 [s] the stop's time."""
        self.q_from, self.t0 = np.array(q_from, dtype=float), t0
        self.v_lift: Array = np.linalg.pinv(J_model_B) @ np.array([0.0, 0.0, spec.lift_speed])
        self.duration = spec.lift / spec.lift_speed  # [s]

    def reference(self, t: float) -> tuple[Array, Array]:
        """(q_ref, v_ref) at t [s]: lifting until `duration` has passed, then held still."""
        elapsed = min(max(t - self.t0, 0.0), self.duration)
        q = self.q_from + self.v_lift * elapsed
        v = self.v_lift.copy() if t - self.t0 < self.duration else np.zeros_like(self.v_lift)
        return q, v
