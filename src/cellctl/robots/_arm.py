"""`Arm`: one robot description with its kinematics, ready to use."""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.kinematics import (
    ArmDescription,
    CrsGeometry,
    IKSolution,
    fk_batch,
    ik_batch,
    jacobian_batch,
    load_description,
    solve_ik,
)
from cellctl.kinematics.jacobian import FRAMES

if TYPE_CHECKING:  # pinocchio is imported on first use (≈ 0.1 s): a viewer never needs it
    import pinocchio as pin

    from cellctl.kinematics.pinocchio_model import ToolChain

ROBOTS_DIR = Path(__file__).resolve().parents[3] / "robots"  # the repository's robots/ folder


def robot_path(name_or_path: str | Path) -> Path:
    """A robot file: a path to a .toml, or a name under robots/ (valid names listed on error)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return path
    candidate = ROBOTS_DIR / f"{name_or_path}.toml"
    if not candidate.exists():
        known = sorted(p.stem for p in ROBOTS_DIR.glob("*.toml"))
        raise ConfigError(
            f"no robot named {name_or_path!r} in {ROBOTS_DIR}; known: {', '.join(known)}"
        )
    return candidate


class Arm:
    """The CRS-family arm of a robot file: FK, IK and Jacobians on DH joint angles q = θ1…θ5.

    The tool frame T is DH frame 5 (d5 past the wrist); a pen or other tool offset is set per
    cell on top of it. Poses are X_BT (4, 4) in metres.
    """

    def __init__(self, description: ArmDescription) -> None:
        self.description = description
        joints = description.joints
        self.geometry = CrsGeometry.from_dh(
            [(j.alpha, j.a, j.d) for j in joints],
            tuple(j.lower for j in joints),
            tuple(j.upper for j in joints),
            source=description.source,
            column_radius=description.base_column.radius,
            column_height=description.base_column.height,
        )
        self._lower = np.array(self.geometry.lower)
        self._upper = np.array(self.geometry.upper)
        self._lower.flags.writeable = False
        self._upper.flags.writeable = False

    @property
    def name(self) -> str:
        return self.description.name

    @property
    def lower(self) -> Array:
        """Lower joint limits (5,) [rad], read-only."""
        return self._lower

    @property
    def upper(self) -> Array:
        """Upper joint limits (5,) [rad], read-only."""
        return self._upper

    @cached_property
    def model(self) -> pin.Model:
        """The pinocchio model (built on first use)."""
        from cellctl.kinematics.pinocchio_model import build_model

        return build_model(self.description)

    def urdf(self) -> str:
        """An equivalent URDF document."""
        from cellctl.kinematics.pinocchio_model import urdf

        return urdf(self.description)

    @cached_property
    def _tool_chain(self) -> ToolChain:
        # Single calls go through pinocchio (≈2 µs, where numpy on one pose costs ≈20 µs);
        # batches through the closed form. The tests hold the two to 1e-12. One chain (one
        # pinocchio Data) per Arm: an Arm is not to be shared between threads.
        from cellctl.kinematics.pinocchio_model import ToolChain

        return ToolChain(self.model)

    def fk(self, q: Array) -> Array:
        """X_BT: q (5,) → (4, 4), or q (N, 5) → (N, 4, 4)."""
        q = np.asarray(q, dtype=float)
        if q.shape == (5,):
            return self._tool_chain.fk(q)
        if q.ndim == 2 and q.shape[1] == 5:
            return fk_batch(self.geometry, q)
        raise ValueError(f"q must be (5,) or (N, 5), got {q.shape}")

    def jacobian(self, q: Array, frame: str = "base") -> Array:
        """Geometric Jacobian (6, 5) for q (5,), or (N, 6, 5) for (N, 5); linear rows first."""
        q = np.asarray(q, dtype=float)
        if q.shape == (5,):
            if frame not in FRAMES:
                raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
            return self._tool_chain.jacobian(q, frame)
        if q.ndim == 2 and q.shape[1] == 5:
            return jacobian_batch(self.geometry, q, frame)
        raise ValueError(f"q must be (5,) or (N, 5), got {q.shape}")

    def solve_ik(self, X_BT: Array, q_ref: Array | None = None) -> IKSolution:
        """All solutions within limits, their branches and the orientation residual."""
        return solve_ik(self.geometry, X_BT, q_ref)

    def ik(self, X_BT: Array, q_ref: Array | None = None) -> Array:
        """(k, 5) [rad]: every solution within limits, nearest to q_ref first.

        Raises UnreachableError (its `reason` says why) when there is none. An orientation the
        arm cannot take is projected onto the nearest reachable one; `solve_ik` reports the
        residual.
        """
        return solve_ik(self.geometry, X_BT, q_ref).q

    def ik_batch(self, X_BT: Array) -> tuple[Array, Array]:
        """For (N, 4, 4) targets: (solutions (N, 4, 5), valid (N, 4) bool); invalid rows are NaN."""
        solutions, valid, _ = ik_batch(self.geometry, X_BT)
        return solutions, valid

    def ik_batch_residual(self, X_BT: Array) -> tuple[Array, Array, Array]:
        """As ik_batch, plus the orientation residual (N,) [rad] of each target."""
        return ik_batch(self.geometry, X_BT)

    def within_limits(self, q: Array) -> bool:
        """True when every joint of q (5,) lies inside its limits."""
        q = np.asarray(q, dtype=float)
        return bool(np.all((q >= self._lower) & (q <= self._upper)))

    def __repr__(self) -> str:
        return f"Arm({self.name!r})"


def load_arm(name_or_path: str | Path) -> Arm:
    """Load a robot: a name under robots/ ("crs-a255") or a path to a robot file."""
    return Arm(load_description(robot_path(name_or_path)))
