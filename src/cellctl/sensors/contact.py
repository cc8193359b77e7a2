"""The pen on the palette: a compliant contact with damping and Coulomb friction in the plane.

The tool tip T is the pen's tip at rest; the pen rides on a spring in its holder, so pressing
it δ into the palette (δ = −z of the tip in P, the palette's surface being P's xy plane) pushes
back along the palette normal with

    F_n = max(0, k·δ + c·δ̇)     while δ > 0, and 0 off the surface

(the max keeps a fast lift-off from pulling the pen down: a contact only pushes). In the plane,
Coulomb friction opposes the tip's sliding velocity v_t relative to the palette,
F_t = −μ·F_n·v_t/|v_t|, regularised below `slip_velocity` (a linear ramp: the pen's tip and the
paper flex a little before they slide), which keeps the force continuous for the integrator.

All in P: the result is the force the palette exerts on the pen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from cellctl.errors import ConfigError
from cellctl.geometry import Array


class ContactForce(NamedTuple):
    F_P: Array  # (3,) [N] force on the pen, in P (z: the normal push, x, y: friction)
    normal: float  # [N] F_n ≥ 0
    penetration: float  # [m] δ, > 0 in contact


@dataclass(frozen=True)
class ContactSpec:
    """The pen's spring, the paper's damping and friction. Estimates for a felt pen on a spring
    holder on paper over a rigid palette."""

    stiffness: float = 1000.0  # [N/m] pen spring in series with the paper: 1 N per mm
    damping: float = 5.0  # [N·s/m]
    friction: float = 0.3  # [-] Coulomb coefficient μ, felt tip on paper
    slip_velocity: float = 1e-3  # [m/s] below this friction ramps linearly to zero

    def __post_init__(self) -> None:
        for name in ("stiffness", "damping", "friction", "slip_velocity"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"ContactSpec.{name}: expected a number, got {value!r}")
            if not math.isfinite(value) or value < 0.0:
                raise ConfigError(f"ContactSpec.{name}: must be finite and ≥ 0, got {value}")
        if self.stiffness <= 0.0 or self.slip_velocity <= 0.0:
            raise ConfigError("ContactSpec.stiffness and slip_velocity must be > 0")


class PenContact:
    """Evaluates the contact force for the tip's position and velocity in P."""

    def __init__(self, spec: ContactSpec | None = None) -> None:
        self.spec = spec or ContactSpec()

    def force(self, p_P: ArrayLike, v_P: ArrayLike) -> ContactForce:
        """Tip position p_P (3,) [m] and velocity v_P (3,) [m/s] relative to the palette, in P."""
        s = self.spec
        p, v = np.asarray(p_P, dtype=float), np.asarray(v_P, dtype=float)
        depth = -float(p[2])
        if depth <= 0.0:
            return ContactForce(np.zeros(3), 0.0, depth)
        normal = max(0.0, s.stiffness * depth - s.damping * float(v[2]))
        speed = math.hypot(float(v[0]), float(v[1]))
        share = 1.0 / s.slip_velocity if speed < s.slip_velocity else 1.0 / speed
        Ft = -s.friction * normal * share
        return ContactForce(np.array([Ft * v[0], Ft * v[1], normal]), normal, depth)
