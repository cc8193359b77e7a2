"""Touch-off registration of the tracker source: the pen tip touches fiducial marks on the
source's housing, and the robot's own FK says where they are in B.

No tracker measurement can tell a shift of the source from a constant in the field's
distortion (`calibration.fit`, the gauge). The housing can: it carries small cones at known
places in the source frame S (the housing's drawing), the robot seats the pen tip in each, and
the encoders through FK give each cone's apex in B. Kabsch on those pairs gives X_BS without
the tracker at all; the fit then takes its position from them, so that the field correction is
free to carry the field's mean.

The cell's housing (`MARKS_S_DEFAULT`): a plate on the source's top face, its top 30 mm above
S's origin (the coils' centre), with three cones on an equilateral triangle of 70 mm sides
centred over S's z axis, one of them on +y. A touch is a move (at the arm's limits) to a point
`approach_m` above the cone along the tool's approach, a settle, a guarded descent at
`touch_speed_m_s` into the cone, a dwell while the encoders are read, and a retract to the
approach point; the marks are visited in the order that makes the whole shortest, ending with
the move to the collection's first stop.

On the simulated cell the tip is put on the true apex (the cone centres it: a planned point
within the cone's capture ends at the apex) and the touch reads FK of the encoders (the joint
angles rounded to their resolution) plus a seating error of `touch_error_m` RMS per axis.

Kabsch's error from N marks with σ per axis (`registration_error_rms`, to first order): the
centroid to σ/√N per axis, the rotation to about σ/√(Σ r_k²/2) about each axis in the marks'
plane (r_k their distances from the centroid), less about its normal; S's origin sits 30 mm
below the centroid, so the rotation's error adds to the position's. Here (σ = 0.05 mm): 0.066
mm and 0.092° RMS. The fit (`calibration.fit`) takes the rotation from the tracker's stops
instead (0.001–0.008°) and the position from the marks under that rotation (0.01–0.09 mm).

The marks' places in S are the housing's drawing, taken as exact here. On a real source the
coils' centre is known from the housing only to its maker's tolerance; that error goes
straight into X_BS's position (and the correction then carries the difference: the cell's
composite X_BS · D⁻¹ does not change).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from cellctl.calibration.collect import _limits, ruckig_move_time
from cellctl.errors import UnreachableError
from cellctl.geometry import Array, pitch_roll_target, transform
from cellctl.robots import Arm

_SIDE_M = 0.070  # [m] the triangle's side
_TOP_M = 0.030  # [m] the plate's top above S's origin
_R_M = _SIDE_M / math.sqrt(3.0)  # [m] the triangle's circumradius
MARKS_S_DEFAULT: tuple[tuple[float, float, float], ...] = tuple(
    (
        round(_R_M * math.cos(math.radians(a)), 6),
        round(_R_M * math.sin(math.radians(a)), 6),
        _TOP_M,
    )
    for a in (90.0, 210.0, 330.0)
)  # [m] the cones' apexes in S


@dataclass(frozen=True)
class RegistrationSpec:
    """The source housing's fiducial marks and how the pen tip touches them."""

    marks_S: tuple[tuple[float, float, float], ...] = MARKS_S_DEFAULT  # [m] apexes in S
    approach_m: float = 0.005  # [m] the guarded descent into each cone, along the tool's axis
    touch_speed_m_s: float = 0.01  # [m/s] its speed
    settle_s: float = 0.05  # [s] at the approach point, before the descent
    dwell_s: float = 0.1  # [s] seated in the cone while the encoders are read
    touch_error_m: float = 0.05e-3  # [m] RMS per axis of a touch's seating (simulated)
    pitch_rad: float = 0.0  # [rad] the tool's pitch while touching (0: straight down)

    def __post_init__(self) -> None:
        marks = np.asarray(self.marks_S, dtype=float)
        if marks.ndim != 2 or marks.shape[1] != 3 or len(marks) < 3:
            raise ValueError(
                f"RegistrationSpec.marks_S: need ≥ 3 points (x, y, z) [m], got shape {marks.shape}"
            )
        spread = np.linalg.svd(marks - marks.mean(axis=0), compute_uv=False)
        if spread[1] < 0.01:
            raise ValueError(
                "RegistrationSpec.marks_S: the marks are (nearly) on a line; need them spread "
                f"≥ 10 mm across it (got {1e3 * spread[1]:.1f} mm)"
            )
        for name in ("approach_m", "touch_speed_m_s"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"RegistrationSpec.{name} must be > 0, got {getattr(self, name)}")
        for name in ("settle_s", "dwell_s", "touch_error_m"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"RegistrationSpec.{name} must be ≥ 0, got {getattr(self, name)}")

    @property
    def marks(self) -> Array:
        """(N, 3) [m] the apexes in S."""
        return np.asarray(self.marks_S, dtype=float)

    @property
    def descent_s(self) -> float:
        """[s] one guarded descent."""
        return self.approach_m / self.touch_speed_m_s


def kabsch(a: Array, b: Array) -> tuple[Array, Array]:
    """R (3, 3), t (3,) minimising Σ|R·a_k + t − b_k|² over paired points (N, 3)."""
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    R = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return R, cb - R @ ca


def registration_error_rms(spec: RegistrationSpec) -> tuple[float, float]:
    """The RMS error of Kabsch on `spec`'s marks with `spec.touch_error_m` per axis, to first
    order: (position of S's origin [m], rotation angle [rad]). From the linearized fit
    p_k = m_k + θ × m_k + t + n_k: covariance σ²·(JᵀJ)⁻¹, J_k = [−[m_k]×, I]."""
    J = np.concatenate([np.hstack([-_skew(m), np.eye(3)]) for m in spec.marks])
    cov = spec.touch_error_m**2 * np.linalg.inv(J.T @ J)
    return float(np.sqrt(np.trace(cov[3:, 3:]))), float(np.sqrt(np.trace(cov[:3, :3])))


def _skew(v: Array) -> Array:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class Registration:
    """The touched marks: where each apex (known in S) was found in B."""

    spec: RegistrationSpec
    touched_B: Array  # (N, 3) [m] each mark's apex in B, from FK of the encoders at the touch
    motion_seconds: float | None = None  # [s] the touches' robot motion, if known

    def __post_init__(self) -> None:
        shape = np.shape(self.touched_B)
        if shape != (len(self.spec.marks_S), 3):
            raise ValueError(
                f"Registration.touched_B: shape {shape}, need ({len(self.spec.marks_S)}, 3): "
                "one point per mark"
            )

    @property
    def X_BS(self) -> Array:
        """(4, 4) the source in B from the marks alone (Kabsch)."""
        R, t = kabsch(self.spec.marks, np.asarray(self.touched_B))
        return transform(R, t)

    @property
    def residual_mm(self) -> float:
        """[mm] RMS of |X_BS·m_k − p_k| over the marks (the fiducial registration error)."""
        X = self.X_BS
        d = self.spec.marks @ X[:3, :3].T + X[:3, 3] - np.asarray(self.touched_B)
        return 1e3 * float(np.sqrt(np.mean(np.sum(d**2, axis=1))))


class TouchPlan(NamedTuple):
    """The touches in visiting order and the time they take."""

    order: tuple[int, ...]  # mark indices, in the order touched
    q_touch: Array  # (N, 5) [rad] seated in each cone, in `order`
    q_approach: Array  # (N, 5) [rad] above each
    move_s: Array  # (N − 1,) [s] from one approach point to the next
    retract_s: Array  # (N,) [s] from each cone back to its approach point
    touch_s: float  # [s] per mark: settle, descent and dwell
    onward_s: float  # [s] from the last approach point to the collection's first stop (0: none)

    @property
    def motion_seconds(self) -> float:
        """[s] the touches, the moves between them and on to the collection (the move to the
        first approach point is not counted, as the collection's to its first stop is not)."""
        touches = len(self.q_touch) * self.touch_s
        return float(self.move_s.sum() + self.retract_s.sum() + touches + self.onward_s)


def plan_touches(
    arm: Arm, spec: RegistrationSpec, X_BS: Array, *, q_next: Array | None = None
) -> TouchPlan:
    """The touches of the marks on a source at X_BS (the cell's layout), in the order that is
    shortest, ending with the move to `q_next` (the collection's first stop) if given; timed
    at the arm's limits. Raises UnreachableError naming a mark the tip cannot be seated in."""
    marks_B = spec.marks @ X_BS[:3, :3].T + X_BS[:3, 3]
    q_touch, q_approach = [], []
    for k, p in enumerate(marks_B):
        touch = pitch_roll_target(p, spec.pitch_rad, 0.0)
        above = transform(touch[:3, :3], p - spec.approach_m * touch[:3, 2])
        try:
            qa = arm.ik(above)[0]
            q_approach.append(qa)
            q_touch.append(arm.ik(touch, qa)[0])
        except UnreachableError as exc:
            raise UnreachableError(
                exc.reason,
                f"registration mark {k} at {np.round(1e3 * p, 1).tolist()} mm in B: {exc.detail}",
            ) from None
    v, a, j = _limits(arm)
    n = len(marks_B)
    leg = np.array(
        [
            [ruckig_move_time(q_approach[i], q_approach[k], v, a, j) for k in range(n)]
            for i in range(n)
        ]
    )
    onward = np.array(
        [0.0 if q_next is None else ruckig_move_time(q, q_next, v, a, j) for q in q_approach]
    )

    def cost(order: tuple[int, ...]) -> float:
        return float(sum(leg[i, k] for i, k in itertools.pairwise(order)) + onward[order[-1]])

    best = min(itertools.permutations(range(n)), key=cost)
    idx = list(best)
    qt, qa_ = np.array(q_touch)[idx], np.array(q_approach)[idx]
    return TouchPlan(
        order=best,
        q_touch=qt,
        q_approach=qa_,
        move_s=np.array([leg[i, k] for i, k in itertools.pairwise(best)]),
        retract_s=np.array([ruckig_move_time(qt[k], qa_[k], v, a, j) for k in range(n)]),
        touch_s=spec.settle_s + spec.descent_s + spec.dwell_s,
        onward_s=float(onward[best[-1]]),
    )


def touch_marks(
    arm: Arm, spec: RegistrationSpec, plan: TouchPlan, *, seed: int = 0
) -> Registration:
    """The simulated touches: FK of the encoders at each seated pose, plus the seating error
    (`spec.touch_error_m` per axis, from `seed`), back in the marks' own order."""
    resolution = np.array([jt.encoder_resolution for jt in arm.description.joints])
    rng = np.random.default_rng([seed, 0x70C4])
    touched = np.empty((len(plan.order), 3))
    for k, q_true in zip(plan.order, plan.q_touch, strict=True):
        q_encoders = np.round(q_true / resolution) * resolution
        touched[k] = arm.fk(q_encoders)[:3, 3] + rng.normal(scale=spec.touch_error_m, size=3)
    return Registration(spec, touched, plan.motion_seconds)
