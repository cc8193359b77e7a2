"""IK on and near the singular configurations of docs/kinematics.md, and at the joint limits."""

from __future__ import annotations

import collections
import itertools
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from cellctl.errors import UnreachableError, UnreachableReason
from cellctl.geometry import pitch_roll_target
from cellctl.kinematics import BRANCHES

from .helpers import (
    GEN_TOL,
    POS_TOL,
    ROT_TOL,
    duplicate_pairs,
    nearest_diff,
    pose_errors,
    same_solution_set,
    tip_inside_column,
)


def _check(arm, X: np.ndarray, Q: np.ndarray, q_gen: np.ndarray | None, where: str) -> None:
    """Finite, inside the limits, reproducing X, no duplicates, and q_gen among them."""
    assert Q.ndim == 2 and Q.shape[1] == 5 and len(Q) >= 1, f"{where}: no solution"
    assert np.all(np.isfinite(Q)), f"{where}: NaN in {Q}"
    assert np.all(arm.lower <= Q) and np.all(arm.upper >= Q), f"{where}: outside limits {Q}"
    dp, dr = pose_errors(arm.fk(Q), np.broadcast_to(X, (len(Q), 4, 4)))
    assert dp <= POS_TOL, f"{where}: position error {dp:.3g} m"
    assert dr <= ROT_TOL, f"{where}: rotation error {dr:.3g} rad"
    dups = duplicate_pairs(Q)
    assert not dups, f"{where}: the same solution twice (rows, max diff): {dups}\n{Q}"
    if q_gen is not None:
        assert nearest_diff(Q, q_gen) < GEN_TOL, f"{where}: {q_gen.tolist()} not among\n{Q}"


def _both_paths(arm, X: np.ndarray, q_gen: np.ndarray | None, where: str, q_ref=None):
    sol = arm.solve_ik(X, q_ref)
    _check(arm, X, sol.q, q_gen, f"{where} [single]")
    sols, valid = arm.ik_batch(X[None])
    batch = sols[0][valid[0]]
    _check(arm, X, batch, q_gen if q_ref is None else None, f"{where} [batch]")
    return sol, sols[0], valid[0]


def _sides(branches) -> collections.Counter:
    return collections.Counter(b.split("/")[0] for b in branches)


@pytest.fixture(scope="module")
def stretch_configs(arm):
    """θ1, θ2, θ4, θ5 random within the limits (1e-3 clear of them), θ3 to be set; tip clear of
    the base column; plus the configurations hypothesis found."""
    rng = np.random.default_rng(31)
    lo, hi = arm.lower + 1e-3, arm.upper - 1e-3
    q = rng.uniform(lo, hi, size=(400, 5))
    q = np.vstack([q, [[1.0, -2.5, 0, 0, 0], [0.3, -0.8, 0, 0.4, 0.2], [1.0, -1e-3, 0, 1.5, 0]]])
    q[:, 2] = 0.0
    X = arm.fk(q)
    g = arm.geometry
    keep = ~tip_inside_column(X, g.column_radius + 0.01, g.column_height)
    return q[keep]


# ----------------------------------------------------------------------- stretched arm, θ3 = 0


def test_stretched_arm_single_path_returns_one_elbow(arm, stretch_configs):
    """At θ3 = 0 elbow+ and elbow− coincide: one solution per waist side, not two."""
    bad = []
    for q in stretch_configs:
        X = arm.fk(q)
        sol = arm.solve_ik(X)
        doubled = [side for side, n in _sides(sol.branches).items() if n > 1]
        if doubled:
            rows = [k for k, b in enumerate(sol.branches) if b.startswith(doubled[0])]
            gap = np.abs(sol.q[rows[0]] - sol.q[rows[1]]).max()
            bad.append((q.tolist(), sol.branches, gap))
        assert np.all(np.isfinite(sol.q)), f"q = {q.tolist()}: NaN in {sol.q}"
        dp, dr = pose_errors(arm.fk(sol.q), np.broadcast_to(X, (len(sol.q), 4, 4)))
        assert dp <= POS_TOL and dr <= ROT_TOL, f"q = {q.tolist()}: {dp:.3g} m, {dr:.3g} rad"
        assert nearest_diff(sol.q, q) < GEN_TOL, f"q = {q.tolist()} not among {sol.q}"
    assert not bad, (
        f"{len(bad)} of {len(stretch_configs)} stretched targets return both elbow branches "
        f"(one solution twice, ~1e-8 apart). First: q = {bad[0][0]} → {bad[0][1]}, rows "
        f"{bad[0][2]:.3g} rad apart"
    )


def test_stretched_arm_batch_path_returns_one_elbow(arm, stretch_configs):
    X = arm.fk(stretch_configs)
    sols, valid = arm.ik_batch(X)
    both = (valid[:, 0] & valid[:, 1]) | (valid[:, 2] & valid[:, 3])
    for i in range(len(X)):
        Q = sols[i][valid[i]]
        assert len(Q) >= 1 and np.all(np.isfinite(Q))
        dp, dr = pose_errors(arm.fk(Q), np.broadcast_to(X[i], (len(Q), 4, 4)))
        assert dp <= POS_TOL and dr <= ROT_TOL
        assert nearest_diff(Q, stretch_configs[i]) < GEN_TOL
    first = np.flatnonzero(both)[:1]
    assert not both.any(), (
        f"{both.sum()} of {len(X)} stretched targets have both elbow columns valid; first "
        f"q = {stretch_configs[first].tolist()}"
    )


def test_stretched_arm_paths_agree(arm, stretch_configs):
    mismatch = []
    for q in stretch_configs:
        X = arm.fk(q)
        single = arm.solve_ik(X).q
        sols, valid = arm.ik_batch(X[None])
        if not same_solution_set(single, sols[0][valid[0]], tol=GEN_TOL):
            mismatch.append((q.tolist(), len(single), int(valid.sum())))
    assert not mismatch, (
        f"{len(mismatch)} stretched targets: single and batch paths differ; first q = "
        f"{mismatch[0][0]}: {mismatch[0][1]} single vs {mismatch[0][2]} batch solutions"
    )


def test_stretched_at_exactly_full_reach(arm):
    """A target built from the geometry with the wrist centre at a2 + a3: one solution each side."""
    g = arm.geometry
    for azimuth, elevation in [(0.0, 0.0), (0.8, 0.4), (-2.0, 1.2), (2.5, -0.3)]:
        r = g.a2 + g.a3
        wrist = np.array(
            [
                math.cos(azimuth) * r * math.cos(elevation),
                math.sin(azimuth) * r * math.cos(elevation),
                g.d1 + r * math.sin(elevation),
            ]
        )
        X = pitch_roll_target(wrist - [0.0, 0.0, g.d5], 0.0, 0.3)  # tool straight down
        try:
            sol = arm.solve_ik(X)
        except UnreachableError as err:
            assert err.reason is UnreachableReason.JOINT_LIMITS, err
            continue
        _check(arm, X, sol.q, None, f"azimuth {azimuth}, elevation {elevation}")
        assert max(_sides(sol.branches).values()) == 1, sol.branches


# ----------------------------------------------------------------------- near the stretched arm


@pytest.mark.parametrize("theta3", [1e-4, -1e-4])
def test_near_stretched_distinct_elbows(arm, stretch_configs, theta3):
    """|θ3| = 1e-4: two distinct elbow branches, the generating one among them, no NaN."""
    for q0 in stretch_configs[:150]:
        q = q0.copy()
        q[2] = theta3
        X = arm.fk(q)
        sol, _, _ = _both_paths(arm, X, q, f"q = {q.tolist()}")
        # The mirrored elbow (θ3 → −θ3) stays within the limits here: both are returned.
        side = "front" if math.cos(q[0] - math.atan2(X[1, 3], X[0, 3])) > 0 else "back"
        assert _sides(sol.branches)[side] == 2, f"q = {q.tolist()}: {sol.branches}"


@pytest.mark.parametrize("theta3", [1e-7, -1e-7])
def test_near_stretched_at_the_round_off_floor(arm, stretch_configs, theta3):
    """|θ3| = 1e-7 moves the tip by ~a·θ3²/4 ≈ 6e-16 m: numerically this is the stretched pose.

    Either one elbow or both may come back; never NaN, never the same elbow twice, always
    reproducing the pose, and the generating configuration within GEN_TOL + |θ3| (the collapse
    onto θ3 = 0 is allowed)."""
    for q0 in stretch_configs[:150]:
        q = q0.copy()
        q[2] = theta3
        X = arm.fk(q)
        sol = arm.solve_ik(X)
        sols, valid = arm.ik_batch(X[None])
        for Q, names, path in (
            (sol.q, sol.branches, "single"),
            (
                sols[0][valid[0]],
                tuple(b for b, v in zip(BRANCHES, valid[0], strict=True) if v),
                "batch",
            ),
        ):
            where = f"q = {q.tolist()} [{path}]"
            assert len(Q) >= 1 and np.all(np.isfinite(Q)), where
            assert np.all(arm.lower <= Q) and np.all(arm.upper >= Q), where
            dp, dr = pose_errors(arm.fk(Q), np.broadcast_to(X, (len(Q), 4, 4)))
            assert dp <= POS_TOL and dr <= ROT_TOL, f"{where}: {dp:.3g} m, {dr:.3g} rad"
            assert len(set(names)) == len(names), f"{where}: {names}"
            assert not duplicate_pairs(Q, tol=1e-12), f"{where}: identical rows\n{Q}"
            assert nearest_diff(Q, q) < GEN_TOL + abs(theta3), f"{where}: not among\n{Q}"


# ------------------------------------------------------------------ tool point on the waist axis


def _on_axis_straight_down(theta1: float, theta2: float, theta5: float) -> np.ndarray:
    """a2 = a3: cos θ2 + cos(θ2 + θ3) = 0 for θ3 = −π − 2θ2; φ = 0 puts the tool on the axis."""
    theta3 = -math.pi - 2.0 * theta2
    return np.array([theta1, theta2, theta3, -(theta2 + theta3), theta5])


def _on_axis_straight_up(theta1: float, theta2: float, theta5: float) -> np.ndarray:
    """As above with φ = −π: θ4 = θ2 (mod 2π)."""
    theta3 = -math.pi - 2.0 * theta2
    return np.array([theta1, theta2, theta3, theta2, theta5])


VERTICAL_ON_AXIS = [
    builder(t1, t2, t5)
    for builder in (_on_axis_straight_down, _on_axis_straight_up)
    for t1, t2, t5 in itertools.product((0.0, 0.7, -2.0), (-1.3, -1.45, -1.5), (0.0, 0.4, -3.0))
]


@pytest.mark.parametrize("q", VERTICAL_ON_AXIS, ids=lambda q: np.array2string(q, precision=3))
def test_wrist_over_base_axis_tool_vertical(arm, q):
    """θ1 is free; only θ1 − θ5 matters. Finite solutions reproducing the pose; with q_ref = q
    the generating configuration itself."""
    assert arm.within_limits(q)
    X = arm.fk(q)
    g = arm.geometry
    assert math.hypot(X[0, 3], X[1, 3]) < 1e-12 and math.hypot(X[0, 2], X[1, 2]) < 1e-12
    assert not tip_inside_column(X, g.column_radius, g.column_height)
    _both_paths(arm, X, None, f"q = {q.tolist()}")
    sol = arm.solve_ik(X, q_ref=q)
    _check(arm, X, sol.q, q, f"q = {q.tolist()}, q_ref = q")
    assert np.abs(sol.q[0] - q).max() < GEN_TOL


def _solve_theta2(arm, theta3: float, theta4: float, radial) -> list[float]:
    """Every θ2 within the shoulder's limits with radial(θ2) = 0."""
    lo, hi = float(arm.lower[1]), float(arm.upper[1])
    grid = np.linspace(lo, hi, 721)
    values = [radial(t, theta3, theta4) for t in grid]
    roots = []
    for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:], strict=True):
        if fa == 0.0:
            roots.append(float(a))
        elif fa * fb < 0:
            roots.append(brentq(radial, a, b, args=(theta3, theta4), xtol=1e-16, rtol=1e-15))
    return roots


def _tilted_cases(arm, radial):
    cases = []
    for theta3, theta4 in [(-0.5, 1.0), (0.6, -0.3), (-1.0, 1.5), (1.2, -1.6), (-2.0, 0.4)]:
        for theta2 in _solve_theta2(arm, theta3, theta4, radial):
            for theta1 in (0.9, -2.4):
                q = np.array([theta1, theta2, theta3, theta4, -0.5])
                X = arm.fk(q)
                g = arm.geometry
                if arm.within_limits(q) and not tip_inside_column(
                    X, g.column_radius, g.column_height
                ):
                    cases.append(q)
    assert len(cases) >= 6
    return cases


def test_tool_point_on_base_axis_tilted_approach(arm):
    """θ1 comes from the approach's horizontal part: the generating q is among the solutions."""
    g = arm.geometry

    def tip_radial(t2, t3, t4):
        return g.a2 * math.cos(t2) + g.a3 * math.cos(t2 + t3) - g.d5 * math.sin(t2 + t3 + t4)

    for q in _tilted_cases(arm, tip_radial):
        X = arm.fk(q)
        assert math.hypot(X[0, 3], X[1, 3]) < 1e-12
        assert math.hypot(X[0, 2], X[1, 2]) > 0.05
        _both_paths(arm, X, q, f"q = {q.tolist()}")


def test_wrist_centre_on_base_axis_tilted_approach(arm):
    g = arm.geometry

    def wrist_radial(t2, t3, _t4):
        return g.a2 * math.cos(t2) + g.a3 * math.cos(t2 + t3)

    for q in _tilted_cases(arm, wrist_radial):
        X = arm.fk(q)
        wrist = X[:3, 3] - g.d5 * X[:3, 2]
        assert math.hypot(wrist[0], wrist[1]) < 1e-12
        _both_paths(arm, X, q, f"q = {q.tolist()}")


@pytest.mark.parametrize("roll", [0.0, 1.1, -2.9])
@pytest.mark.parametrize("pitch", [0.0, math.pi, -math.pi])
def test_tool_approach_vertical_off_axis(arm, pitch, roll):
    """Straight down (pitch 0) or up (±π) away from the axis: θ1 is set by the tip alone."""
    rng = np.random.default_rng(41)
    count = 0
    for _ in range(60):
        position = rng.uniform([-0.5, -0.5, -0.1], [0.5, 0.5, 0.7])
        if math.hypot(position[0], position[1]) < 0.1:
            continue
        X = pitch_roll_target(position, pitch, roll)
        try:
            sol = arm.solve_ik(X)
        except UnreachableError as err:
            assert err.reason is not UnreachableReason.INSIDE_BASE_COLUMN
            continue
        _check(arm, X, sol.q, None, f"position {position.tolist()}")
        sols, valid = arm.ik_batch(X[None])
        assert same_solution_set(sol.q, sols[0][valid[0]], tol=1e-9)
        count += 1
    assert count >= 10


# -------------------------------------------------------------------------------- elbow folded


@pytest.mark.parametrize("pitch", [0.0, 0.5, -1.0, math.pi / 2, -math.pi / 2, math.pi])
def test_elbow_folded_is_beyond_the_elbow_limits(arm, pitch):
    """Wrist centre on the shoulder needs θ3 = ±π (a2 = a3); the elbow stops at ±130°."""
    g = arm.geometry
    assert max(abs(arm.lower[2]), abs(arm.upper[2])) < math.pi
    for azimuth in (0.3, -2.0):
        X = pitch_roll_target((math.cos(azimuth), math.sin(azimuth), 0.0), pitch, 0.2)
        X[:3, 3] = np.array([0.0, 0.0, g.d1]) + g.d5 * X[:3, 2]
        if math.hypot(X[0, 3], X[1, 3]) < 1e-9:
            continue  # tool vertical: the tip sits on the axis, covered above
        for offset in (0.0, 1e-6):  # folded, and 1 µm from folded
            Y = X.copy()
            Y[2, 3] += offset
            with pytest.raises(UnreachableError) as info:
                arm.ik(Y)
            assert info.value.reason is UnreachableReason.JOINT_LIMITS, info.value
            assert any(ch.isdigit() for ch in str(info.value))
            _, valid = arm.ik_batch(Y[None])
            assert not valid.any()


@pytest.mark.parametrize("elbow", ["lower", "upper"])
def test_elbow_at_its_limit(arm, elbow):
    """The most folded elbow the limits allow is still solved, on the limit itself."""
    rng = np.random.default_rng(43)
    theta3 = float(getattr(arm, elbow)[2])
    count = 0
    for q in rng.uniform(arm.lower, arm.upper, size=(80, 5)):
        q[2] = theta3
        X = arm.fk(q)
        g = arm.geometry
        if tip_inside_column(X, g.column_radius, g.column_height):
            continue
        _both_paths(arm, X, q, f"q = {q.tolist()}")
        count += 1
    assert count >= 40


# ------------------------------------------------------------------------------ at the limits


def test_configurations_at_the_joint_limits(arm):
    """Every joint at its lower limit, centre or upper limit (3⁵ combinations): round trip."""
    g = arm.geometry
    levels = [(lo, 0.5 * (lo + hi), hi) for lo, hi in zip(arm.lower, arm.upper, strict=True)]
    count = 0
    for combo in itertools.product(*levels):
        q = np.array(combo)
        X = arm.fk(q)
        if tip_inside_column(X, g.column_radius, g.column_height):
            continue
        sols, valid = arm.ik_batch(X[None])
        for Q in (arm.ik(X), sols[0][valid[0]]):
            assert len(Q) >= 1 and np.all(np.isfinite(Q)), f"q = {q.tolist()}"
            assert np.all(arm.lower <= Q) and np.all(arm.upper >= Q)
            dp, dr = pose_errors(arm.fk(Q), np.broadcast_to(X, (len(Q), 4, 4)))
            assert dp <= POS_TOL and dr <= ROT_TOL, f"q = {q.tolist()}"
            assert nearest_diff(Q, q) < GEN_TOL, f"q = {q.tolist()} not among {Q}"
        count += 1
    assert count > 150


@pytest.mark.parametrize("theta3", [1.192092896e-07, 1e-7, 5e-8])
@pytest.mark.parametrize("limit", ["upper", "lower"])
def test_a_barely_bent_arm_with_the_shoulder_on_its_limit(arm, theta3, limit):
    """θ2 on a limit, θ3 inside the stretch band (hypothesis found θ2 = 0, θ3 = 1.19e-7): the
    straight arm the band snaps to needs θ2 past the limit by ≈ θ3/2, so the IK falls back on the
    bend the target was computed with, and both paths find the generating configuration."""
    q = np.zeros(5)
    q[1] = arm.upper[1] if limit == "upper" else arm.lower[1]
    q[2] = theta3 if limit == "upper" else -theta3  # bending towards the inside of the limit
    X = arm.fk(q)
    sols, valid = arm.ik_batch(X[None])
    for Q in (arm.solve_ik(X).q, sols[0][valid[0]]):
        assert np.all(arm.lower <= Q) and np.all(arm.upper >= Q), Q
        dp, dr = pose_errors(arm.fk(Q), np.broadcast_to(X, (len(Q), 4, 4)))
        assert dp <= POS_TOL and dr <= ROT_TOL
        assert nearest_diff(Q, q) < GEN_TOL + abs(theta3), f"{q.tolist()} not among {Q}"


def test_branch_names_are_the_four_documented():
    assert BRANCHES == ("front/elbow+", "front/elbow−", "back/elbow+", "back/elbow−")
