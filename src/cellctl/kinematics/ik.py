"""Analytic inverse kinematics of the CRS chain: every solution within the joint limits.

The method (the seed's, extended to orientation and to all branches):

1. Waist. The shoulder sits on the waist axis, so the tool point always lies in the arm's
   vertical plane: θ1 = atan2(y, x) or atan2(y, x) + π ("front" and "back" branches).
2. Tool pitch and roll. In the rotated frame, R_1T = RotX(−90°)·RotZ(φ)·RotX(−90°)·RotZ(θ5) with
   φ = θ2 + θ3 + θ4. A target whose approach lies in the arm plane gives φ and θ5 exactly. Any
   other orientation is projected on the nearest reachable one — the (φ, θ5) maximising
   trace(R_targetᵀ·R), found by coordinate ascent from the approach's projection — and the
   geodesic angle left over is reported as `orientation_residual`.
3. Wrist centre = tip − d5·approach; shoulder/elbow by the planar two-link law of cosines:
   cos θ3 = (u² + w² − a2² − a3²) / (2·a2·a3), θ3 = ±acos ("elbow" branches), then θ2, and
   θ4 = φ − θ2 − θ3.

Singular configurations, and what is returned there:

- arm stretched or folded (|cos θ3| = 1): the two elbow branches coincide; one is returned.
- wrist centre on the shoulder (u = w = 0, only when a2 = a3): θ2 is free; q_ref's θ2 is kept
  (−90°, upper arm vertical, without q_ref).
- tool point on the waist axis: θ1 is free for position; it is taken from the approach's
  horizontal part, and if the approach is vertical too (wrist over the base axis, tool straight
  down or up) from q_ref's θ1 (0 without q_ref), the roll θ5 absorbing the rest.

Angles come back as the one representative of each joint angle inside [lower, upper].
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from cellctl.errors import UnreachableError, UnreachableReason
from cellctl.geometry import Array, rotation_angle, tool_rotation_in_arm_plane
from cellctl.kinematics.dh import CrsGeometry

TWO_PI = 2.0 * math.pi
LIMIT_TOL = 1e-9  # [rad] a solution this close outside a limit is clipped onto it
REACH_TOL = 1e-12  # [-] on cos θ3: round-off at the stretched arm is clamped, not refused
STRETCH_TOL = 1e-14  # [-] |cos θ3| this close to 1 is the stretched (or folded) arm: one elbow.
# That is |θ3| < 1.4e-7 rad. There the target's own round-off (1e-16 of the reach) leaves θ3
# undetermined to about 6e-8 rad (seen: ±6e-8 for a truly stretched arm), while any θ3 in that
# band reproduces the position to 1e-15 m; snapping gives one solution instead of two copies.
AXIS_EPS = 1e-12  # [m] or [-]: below this, a point is on the waist axis / a vector is vertical
BRANCHES = ("front/elbow+", "front/elbow−", "back/elbow+", "back/elbow−")


class IKSolution(NamedTuple):
    """All admissible solutions of one target."""

    q: Array  # (k, 5) [rad], nearest to q_ref first (branch order without q_ref)
    orientation_residual: float  # [rad] geodesic angle between target and reached orientation
    branches: tuple[str, ...]  # which of BRANCHES each row is


def _angle_to_reached(t: tuple[float, ...], phi: float, th5: float) -> float:
    """Geodesic angle [rad] between the target R_1T (row-major t) and the reached one.

    From the full relative rotation M = Tᵀ·R, as atan2(|vee(M − Mᵀ)|/2, (tr M − 1)/2): acos of
    the trace alone loses half the digits near zero (1e-16 round-off reads as 1.5e-8 rad).
    """
    r = tool_rotation_in_arm_plane(phi, th5)
    m = [[sum(t[3 * k + i] * r[3 * k + j] for k in range(3)) for j in range(3)] for i in range(3)]
    sin = 0.5 * math.sqrt(
        (m[2][1] - m[1][2]) ** 2 + (m[0][2] - m[2][0]) ** 2 + (m[1][0] - m[0][1]) ** 2
    )
    return math.atan2(sin, 0.5 * (m[0][0] + m[1][1] + m[2][2] - 1.0))


def _in_limits(
    raw: tuple[float, ...], lo: tuple[float, ...], hi: tuple[float, ...]
) -> list[float] | None:
    """The representative of each angle inside [lo, hi], or None when one has none."""
    out = []
    for theta, low, high in zip(raw, lo, hi, strict=True):
        if low <= theta <= high:  # the fast path skips the modulo for angles already inside
            out.append(theta)
            continue
        wrapped = low + (theta - low + LIMIT_TOL) % TWO_PI - LIMIT_TOL
        if wrapped > high + LIMIT_TOL:
            return None
        out.append(min(max(wrapped, low), high))
    return out


def solve_ik(geom: CrsGeometry, X_BT: Array, q_ref: Array | None = None) -> IKSolution:
    """Every solution within limits for one target X_BT (4, 4) [m]; raises UnreachableError.

    Plain-float arithmetic on purpose: one call costs a few microseconds, where numpy's per-call
    overhead on 5-vectors would cost several times that (`ik_batch` is the numpy path).
    """
    X = np.asarray(X_BT, dtype=float)
    if X.shape != (4, 4):
        raise ValueError(f"X_BT must be (4, 4), got {X.shape}")
    (r00, r01, r02, px), (r10, r11, r12, py), (r20, r21, r22, pz), _ = X.tolist()
    entries = (r00, r01, r02, r10, r11, r12, r20, r21, r22, px, py, pz)
    # One sum checks all twelve, but a sum of huge finite entries overflows: look closer then.
    if not math.isfinite(sum(entries)) and not all(map(math.isfinite, entries)):
        raise ValueError("X_BT holds NaN or infinity")
    ref = None if q_ref is None else np.asarray(q_ref, dtype=float).reshape(5).tolist()
    rho = math.hypot(px, py)
    if rho < geom.column_radius and pz < geom.column_height:
        raise UnreachableError(
            UnreachableReason.INSIDE_BASE_COLUMN,
            f"tip ({px:.4f}, {py:.4f}, {pz:.4f}) m is {rho:.4f} m from the waist axis, inside the "
            f"base column (radius {geom.column_radius} m, height {geom.column_height} m)",
        )
    if rho > AXIS_EPS:
        azimuth = math.atan2(py, px)
    elif math.hypot(r02, r12) > AXIS_EPS:
        azimuth = math.atan2(r12, r02)
    else:
        azimuth = ref[0] if ref is not None else 0.0

    lo, hi = geom.lower, geom.upper
    a2, a3, d5 = geom.a2, geom.a3, geom.d5
    found: list[tuple[list[float], str]] = []
    limit_misses: list[str] = []
    reach_misses: list[str] = []
    residual = math.inf
    for back in (False, True):
        t1 = azimuth + math.pi if back else azimuth
        c1, s1 = math.cos(t1), math.sin(t1)
        # The target rotation seen after the waist, R_1T = RotZ(−θ1)·R_BT.
        t00, t01, t02 = c1 * r00 + s1 * r10, c1 * r01 + s1 * r11, c1 * r02 + s1 * r12
        t10, t11, t12 = c1 * r10 - s1 * r00, c1 * r11 - s1 * r01, c1 * r12 - s1 * r02
        phi = math.atan2(-t02, -r22)  # the approach projected on the arm plane
        cp, sp = math.cos(phi), math.sin(phi)
        th5 = math.atan2(-cp * t01 - t10 + sp * r21, cp * t00 - t11 - sp * r20)
        if abs(t12) > 1e-14:  # out of plane: coordinate ascent; exact targets skip it
            for _ in range(4):
                c5, s5 = math.cos(th5), math.sin(th5)
                phi = math.atan2(-t02 - c5 * r20 + s5 * r21, c5 * t00 - s5 * t01 - r22)
                cp, sp = math.cos(phi), math.sin(phi)
                th5 = math.atan2(-cp * t01 - t10 + sp * r21, cp * t00 - t11 - sp * r20)
            residual = min(
                residual, _angle_to_reached((t00, t01, t02, t10, t11, t12, r20, r21, r22), phi, th5)
            )
        else:
            residual = 0.0
        u = c1 * px + s1 * py + d5 * sp  # wrist centre, radial [m]
        w = geom.d1 - (pz + d5 * cp)  # wrist centre, below the shoulder [m]
        dist2 = u * u + w * w
        c3 = (dist2 - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
        if abs(c3) > 1.0 + REACH_TOL:
            reach_misses.append(
                f"wrist centre {math.sqrt(dist2):.4f} m from the shoulder, outside "
                f"[{abs(a2 - a3):.4f}, {a2 + a3:.4f}] m"
            )
            continue
        stretched = abs(c3) > 1.0 - STRETCH_TOL
        elbows: tuple[tuple[float, float], ...]
        if stretched:
            # One elbow: the straight arm. Beside a limit the straight arm can miss it by
            # ≈ |θ3|/2 where one of the two bends within the band stays inside: those next.
            bend = math.sqrt(max(1.0 - c3 * c3, 0.0))
            straight = (math.copysign(1.0, c3), 0.0)
            elbows = (straight, (c3, bend), (c3, -bend)) if bend > 0.0 else (straight,)
        else:
            s3 = math.sqrt(1.0 - c3 * c3)
            elbows = ((c3, s3), (c3, -s3))
        for c3e, s3e in elbows:
            t3 = math.atan2(s3e, c3e)
            if dist2 > 1e-24:
                t2 = math.atan2(w, u) - math.atan2(a3 * s3e, a2 + a3 * c3e)
            else:
                t2 = ref[1] if ref is not None else -math.pi / 2
            q = _in_limits((t1, t2, t3, phi - t2 - t3, th5), lo, hi)
            name = ("back" if back else "front") + ("/elbow+" if s3e >= 0 else "/elbow−")
            if q is None:
                limit_misses.append(name)
                continue
            found.append((q, name))
            if stretched:
                break
    if not found:
        if limit_misses:
            branches = ", ".join(dict.fromkeys(limit_misses))  # a stretched arm's bends repeat
            raise UnreachableError(
                UnreachableReason.JOINT_LIMITS,
                f"branches {branches} reach the tip, each with a joint outside its limits "
                f"(lower {np.round(lo, 4).tolist()}, upper {np.round(hi, 4).tolist()} rad)",
            )
        raise UnreachableError(
            UnreachableReason.BEYOND_REACH, "; ".join(dict.fromkeys(reach_misses))
        )
    if ref is not None and len(found) > 1:
        found.sort(key=lambda f: sum((a - b) ** 2 for a, b in zip(f[0], ref, strict=True)))
    return IKSolution(
        q=np.array([f[0] for f in found]),
        orientation_residual=residual,
        branches=tuple(f[1] for f in found),
    )


def _best_roll(t0: Array, t1: Array, t2: Array, cp: Array, sp: Array) -> Array:
    """θ5 [rad] maximising trace(Tᵀ·R(φ, θ5)) for fixed φ; t0..t2 are the rows of T (N, 3)."""
    roll: Array = np.arctan2(
        -cp * t0[:, 1] - t1[:, 0] + sp * t2[:, 1], cp * t0[:, 0] - t1[:, 1] - sp * t2[:, 0]
    )
    return roll


def _wrap_batch(theta: Array, lo: float, hi: float) -> tuple[Array, NDArray[np.bool_]]:
    """Representatives in [lo, lo + 2π) and whether they are ≤ hi. floor, not np.mod: 5× faster."""
    value = theta - TWO_PI * np.floor((theta - lo + LIMIT_TOL) * (1.0 / TWO_PI))
    ok = value <= hi + LIMIT_TOL
    return np.minimum(np.maximum(value, lo), hi), ok


CHUNK = 4096  # targets per vectorized pass: the working set stays in cache (≈1.3× faster)


def ik_batch(geom: CrsGeometry, X_BT: Array) -> tuple[Array, Array, Array]:
    """All branches for N targets (N, 4, 4).

    Returns (solutions (N, 4, 5) [rad] in BRANCHES order, valid (N, 4) bool, residual (N,) [rad]).
    Invalid entries hold NaN so that they cannot be used by mistake. The branches are the same
    as `solve_ik`'s, but a target on the waist axis with a vertical approach takes θ1 = 0.
    """
    X = np.asarray(X_BT, dtype=float)
    if X.ndim != 3 or X.shape[1:] != (4, 4):
        raise ValueError(f"X_BT must be (N, 4, 4), got {X.shape}")
    n = X.shape[0]
    sols = np.full((n, 4, 5), np.nan)
    valid = np.zeros((n, 4), dtype=bool)
    residual = np.full(n, np.inf)
    for i in range(0, n, CHUNK):
        part = slice(i, i + CHUNK)
        _ik_chunk(geom, X[part], sols[part], valid[part], residual[part])
    sols[~valid] = np.nan
    return sols, valid, residual


def _ik_chunk(geom: CrsGeometry, X: Array, sols: Array, valid: Array, residual: Array) -> None:
    """ik_batch on one chunk, written into the given output views."""
    n = X.shape[0]
    px, py, pz = X[:, 0, 3], X[:, 1, 3], X[:, 2, 3]
    R = X[:, :3, :3]
    rho = np.hypot(px, py)
    approach_h = np.hypot(R[:, 0, 2], R[:, 1, 2])
    azimuth = np.where(
        rho > AXIS_EPS,
        np.arctan2(py, px),
        np.where(approach_h > AXIS_EPS, np.arctan2(R[:, 1, 2], R[:, 0, 2]), 0.0),
    )
    outside_column = ~((rho < geom.column_radius) & (pz < geom.column_height))
    finite = np.all(np.isfinite(X.reshape(n, 16)), axis=1)
    a2, a3, d5 = geom.a2, geom.a3, geom.d5
    c_az, s_az = np.cos(azimuth), np.sin(azimuth)
    for b, back in enumerate((False, True)):
        t1 = azimuth + math.pi if back else azimuth
        c1, s1 = (-c_az, -s_az) if back else (c_az, s_az)
        t0 = c1[:, None] * R[:, 0, :] + s1[:, None] * R[:, 1, :]  # rows of R_1T
        t1r = -s1[:, None] * R[:, 0, :] + c1[:, None] * R[:, 1, :]
        t2r = R[:, 2, :]
        phi = np.arctan2(-t0[:, 2], -t2r[:, 2])
        cp, sp = np.cos(phi), np.sin(phi)

        th5 = _best_roll(t0, t1r, t2r, cp, sp)
        if np.any(np.abs(t1r[:, 2]) > 1e-14):  # some targets out of plane: coordinate ascent
            for _ in range(4):
                c5, s5 = np.cos(th5), np.sin(th5)
                phi = np.arctan2(
                    -t0[:, 2] - c5 * t2r[:, 0] + s5 * t2r[:, 1],
                    c5 * t0[:, 0] - s5 * t0[:, 1] - t2r[:, 2],
                )
                cp, sp = np.cos(phi), np.sin(phi)
                th5 = _best_roll(t0, t1r, t2r, cp, sp)
        # In-plane targets are reached exactly (residual 0); the angle is computed for the rest.
        off = np.flatnonzero(np.abs(t1r[:, 2]) > 1e-14)
        angle = np.zeros(n)
        if off.size:
            c5, s5, cpo, spo = np.cos(th5[off]), np.sin(th5[off]), cp[off], sp[off]
            reached = np.stack(
                [cpo * c5, -cpo * s5, -spo, -s5, -c5, 0.0 * c5, -spo * c5, spo * s5, -cpo], axis=1
            ).reshape(-1, 3, 3)
            target = np.stack([t0[off], t1r[off], t2r[off]], axis=1)  # (k, 3, 3) rows of R_1T
            with np.errstate(invalid="ignore"):  # non-finite targets are invalid rows anyway
                angle[off] = rotation_angle(np.swapaxes(target, 1, 2) @ reached)
        residual[:] = np.minimum(residual, angle)
        u = c1 * px + s1 * py + d5 * sp
        w = geom.d1 - (pz + d5 * cp)
        dist2 = u * u + w * w
        c3 = (dist2 - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
        reachable = (np.abs(c3) <= 1.0 + REACH_TOL) & outside_column & finite
        stretched = np.abs(c3) > 1.0 - STRETCH_TOL
        bent = np.sqrt(1.0 - np.minimum(c3 * c3, 1.0))  # unreachable rows: 0, invalid anyway
        straight = np.where(stretched, np.sign(c3), c3)
        s3 = np.where(stretched, 0.0, bent)
        joints = (t1, phi, th5, u, w, dist2)
        for e, sign in enumerate((1.0, -1.0)):
            k = 2 * b + e
            ok = reachable if e == 0 else reachable & ~stretched  # stretched: one elbow only
            valid[:, k] = _elbow_batch(geom, joints, straight, sign * s3, ok=ok, out=sols[:, k])
            for bend in (1.0, -1.0) if e == 0 else ():  # as solve_ik: the two bends next
                retry = np.flatnonzero(stretched & ok & np.logical_not(valid[:, k]))
                if not len(retry):
                    break
                again = tuple(np.broadcast_to(a, (n,))[retry] for a in joints)
                out = sols[retry, k]
                s3_retry = bend * bent[retry]
                ok_bent = _elbow_batch(geom, again, c3[retry], s3_retry, ok=ok[retry], out=out)
                sols[retry, k] = out
                valid[retry, k] = ok_bent


def _elbow_batch(
    geom: CrsGeometry,
    joints: tuple[Array, ...],
    c3: Array,
    s3: Array,
    *,
    ok: NDArray[np.bool_],
    out: Array,
) -> NDArray[np.bool_]:
    """One elbow's joints (N, 5) into `out`, and which rows are within limits (and `ok`);
    `joints` holds θ1, φ, θ5 and the wrist centre's u, w and u² + w² (N,) of the branch."""
    t1, phi, th5, u, w, dist2 = joints
    a2, a3 = geom.a2, geom.a3
    t3 = np.arctan2(s3, c3)
    t2 = np.where(dist2 > 1e-24, np.arctan2(w, u) - np.arctan2(a3 * s3, a2 + a3 * c3), -math.pi / 2)
    for j, raw in enumerate((t1, t2, t3, phi - t2 - t3, th5)):
        out[:, j], ok_j = _wrap_batch(raw, geom.lower[j], geom.upper[j])
        ok = ok & ok_j
    return ok
