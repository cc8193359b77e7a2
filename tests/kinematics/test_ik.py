"""Analytic IK: random round trips, ordering, unreachable targets, orientation projection."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from hypothesis import assume, given

from cellctl.errors import CellctlError, UnreachableError, UnreachableReason
from cellctl.geometry import pitch_roll_target
from cellctl.kinematics import BRANCHES, solve_ik
from cellctl.robots import load_arm

from .helpers import (
    GEN_TOL,
    HYPOTHESIS,
    N_SINGLE,
    POS_TOL,
    ROT_TOL,
    arm_plane_normal,
    configs_within,
    geodesic,
    joint_diff,
    limits_alias,
    nearest_diff,
    pose_errors,
    rot_axis,
    same_solution_set,
    tip_inside_column,
)

_ARM = load_arm("crs-a255")
NUMBER = re.compile(r"\d+\.\d+")


def _fail_list(idx: np.ndarray, q: np.ndarray, limit: int = 5) -> str:
    return "; ".join(f"#{i}: q = {np.round(q[i], 12).tolist()}" for i in idx[:limit])


# ---------------------------------------------------------------- round trips over 10 000+ targets


def test_batch_round_trip_every_branch(arm, random_configs, batch_ik):
    """Both paths' shared contract, on the batch path over every random target."""
    q, X = random_configs
    sols, valid, residual = batch_ik
    n = len(q)
    assert n >= 10_000
    assert sols.shape == (n, 4, 5)
    assert valid.shape == (n, 4)
    assert valid.dtype == bool
    assert residual.shape == (n,)
    assert np.all(np.isfinite(sols[valid])), "a valid solution holds NaN or infinity"
    assert np.all(np.isnan(sols[~valid])), "an invalid branch is not NaN-filled"
    none = np.flatnonzero(~valid.any(axis=1))
    assert none.size == 0, f"{none.size} targets made by FK got no solution: {_fail_list(none, q)}"

    Q = sols[valid]
    assert np.all(arm.lower <= Q), "a solution is below a lower limit"
    assert np.all(arm.upper >= Q), "a solution is above an upper limit"
    target = np.repeat(X[:, None], 4, axis=1)[valid]
    X_sol = arm.fk(Q)
    dp = np.max(np.abs(X_sol[:, :3, 3] - target[:, :3, 3]), axis=1)
    dr = geodesic(X_sol[:, :3, :3], target[:, :3, :3])
    assert dp.max() <= POS_TOL, f"position error {dp.max():.3g} m"
    assert dr.max() <= ROT_TOL, f"rotation error {dr.max():.3g} rad"

    diff = np.where(valid, np.max(joint_diff(np.nan_to_num(sols), q[:, None]), axis=2), np.inf)
    missing = np.flatnonzero(diff.min(axis=1) >= GEN_TOL)
    assert missing.size == 0, (
        f"{missing.size} generating configurations not among the batch solutions: "
        f"{_fail_list(missing, q)}"
    )


def test_single_round_trip_every_branch(arm, random_configs, single_ik):
    q, X = random_configs
    assert len(single_ik) == N_SINGLE
    for i, sol in enumerate(single_ik):
        Q = sol.q
        assert Q.ndim == 2 and Q.shape[1] == 5 and len(Q) >= 1, f"#{i}: q = {q[i].tolist()}"
        assert np.all(np.isfinite(Q)), f"#{i}: NaN in {Q}"
        assert len(sol.branches) == len(Q)
        assert set(sol.branches) <= set(BRANCHES)
        assert len(set(sol.branches)) == len(sol.branches), f"#{i}: {sol.branches}"
        assert np.all(arm.lower <= Q) and np.all(arm.upper >= Q), f"#{i}: {Q} outside limits"
        dp, dr = pose_errors(arm.fk(Q), np.broadcast_to(X[i], (len(Q), 4, 4)))
        assert dp <= POS_TOL and dr <= ROT_TOL, (
            f"#{i}: q = {q[i].tolist()}: {dp:.3g} m, {dr:.3g} rad"
        )
        assert nearest_diff(Q, q[i]) < GEN_TOL, f"#{i}: q = {q[i].tolist()} not among {Q}"
        assert 0.0 <= sol.orientation_residual <= 1e-12, f"#{i}: in-plane residual"


def test_ik_is_solve_ik_q(arm, random_configs):
    q, X = random_configs
    for i in range(0, 500, 7):
        np.testing.assert_array_equal(arm.ik(X[i]), arm.solve_ik(X[i]).q)
        np.testing.assert_array_equal(arm.ik(X[i], q_ref=q[i]), arm.solve_ik(X[i], q[i]).q)


def test_single_and_batch_paths_agree(random_configs, single_ik, batch_ik):
    """The same set of solutions, and the same branch name for each (batch columns = BRANCHES)."""
    q, _ = random_configs
    sols, valid, _ = batch_ik
    for i, sol in enumerate(single_ik):
        batch = sols[i][valid[i]]
        assert same_solution_set(sol.q, batch, tol=1e-9), (
            f"#{i}: q = {q[i].tolist()}\nsingle {sol.q}\nbatch {batch}"
        )
        for name, row in zip(sol.branches, sol.q, strict=True):
            k = BRANCHES.index(name)
            assert valid[i, k], f"#{i}: single returned {name}, the batch did not"
            np.testing.assert_allclose(sols[i, k], row, rtol=0, atol=1e-9)


def test_batch_residual_is_zero_for_in_plane_targets(random_configs, batch_ik):
    """Every target made by FK is reachable exactly: its residual must be 0 (≤ 1e-12)."""
    q, _ = random_configs
    _, _, residual = batch_ik
    bad = np.flatnonzero(residual > 1e-12)
    assert bad.size == 0, (
        f"{bad.size} of {len(q)} in-plane targets report a batch residual > 1e-12 "
        f"(max {residual.max():.3g} rad); e.g. {_fail_list(bad, q, 2)}"
    )


def test_branch_names_match_the_geometry(random_configs, single_ik, batch_ik):
    """front: θ1 points at the tip; elbow+: θ3 ≥ 0 (the names the docs and callers rely on)."""
    _, X = random_configs
    sols, valid, _ = batch_ik
    azimuth = np.arctan2(X[:, 1, 3], X[:, 0, 3])

    def check(name: str, row: np.ndarray, az: float, where: str) -> None:
        side, elbow = name.split("/")
        assert (math.cos(row[0] - az) > 0) == (side == "front"), f"{where}: {name} θ1 = {row[0]}"
        assert (row[2] >= 0) == (elbow == "elbow+"), f"{where}: {name} θ3 = {row[2]}"

    for i, sol in enumerate(single_ik):
        for name, row in zip(sol.branches, sol.q, strict=True):
            check(name, row, azimuth[i], f"single #{i}")
    for i, k in zip(*np.nonzero(valid[:N_SINGLE]), strict=True):
        check(BRANCHES[k], sols[i, k], azimuth[i], f"batch #{i}")


# ------------------------------------------------------------------------------------ ordering


def test_first_solution_is_nearest_to_q_ref(arm, random_configs):
    _, X = random_configs
    rng = np.random.default_rng(11)
    checked = 0
    for i in range(3000):
        q_ref = rng.uniform(arm.lower, arm.upper)
        Q = arm.ik(X[i], q_ref=q_ref)
        dist = np.linalg.norm(Q - q_ref, axis=1)
        assert dist[0] <= dist.min() + 1e-12, f"#{i}: q_ref = {q_ref.tolist()}, distances {dist}"
        assert same_solution_set(Q, arm.ik(X[i]), tol=1e-12), "q_ref changed the set, not the order"
        checked += len(Q) > 1
    assert checked > 1000


def test_q_ref_at_the_generating_configuration_comes_first(arm, random_configs):
    q, X = random_configs
    for i in range(2000):
        Q = arm.ik(X[i], q_ref=q[i])
        assert np.max(np.abs(Q[0] - q[i])) < GEN_TOL, f"#{i}: q = {q[i].tolist()}, first {Q[0]}"


def test_branch_order_without_q_ref(random_configs, single_ik):
    for sol in single_ik:
        order = [BRANCHES.index(b) for b in sol.branches]
        assert order == sorted(order)


# --------------------------------------------------------------------------- unreachable targets


def _assert_unreachable(arm, X: np.ndarray, reason: UnreachableReason) -> UnreachableError:
    with pytest.raises(UnreachableError) as info:
        arm.ik(X)
    err = info.value
    assert isinstance(err, CellctlError)
    assert err.reason is reason, f"expected {reason}, got {err.reason}: {err}"
    assert NUMBER.search(str(err)), f"the message gives no numbers: {err}"
    assert "nan" not in str(err).lower()
    sols, valid = arm.ik_batch(X[None])
    assert not valid.any(), (
        f"the batch path found {sols[valid]} for a target the single path refuses"
    )
    return err


@pytest.mark.parametrize(
    ("position", "pitch"),
    [
        ((2.0, 0.0, 0.0), 0.0),
        ((0.0, 2.0, 0.3), 0.5),
        ((-1.2, 1.2, 0.5), -1.0),
        ((0.0, 0.0, 2.0), math.pi),
        ((0.3, 0.2, -1.5), 0.0),
    ],
)
def test_beyond_reach(arm, position, pitch):
    err = _assert_unreachable(
        arm, pitch_roll_target(position, pitch, 0.3), UnreachableReason.BEYOND_REACH
    )
    assert "0.508" in str(err), f"the message should give the reach a2 + a3: {err}"


def test_just_beyond_reach(arm):
    """The wrist centre 1 µm beyond a2 + a3 (in front, at shoulder height) is refused."""
    g = arm.geometry
    position = (g.a2 + g.a3 + 1e-6, 0.0, g.d1 - g.d5)
    _assert_unreachable(arm, pitch_roll_target(position, 0.0, 0.0), UnreachableReason.BEYOND_REACH)


@pytest.mark.parametrize(
    "position",
    [
        (0.01, 0.01, 0.05),
        (0.0, 0.0, 0.1),
        (0.07, 0.0, 0.0),
        (-0.05, 0.05, 0.19),
        (0.0, -0.074, 0.15),
    ],
)
def test_inside_base_column(arm, position):
    _assert_unreachable(
        arm, pitch_roll_target(position, 0.0, 0.0), UnreachableReason.INSIDE_BASE_COLUMN
    )


def test_just_outside_base_column_is_not_refused_as_inside(arm):
    g = arm.geometry
    for position in [(g.column_radius + 1e-6, 0.0, 0.1), (0.0, 0.03, g.column_height + 1e-6)]:
        try:
            arm.ik(pitch_roll_target(position, 0.0, 0.0))
        except UnreachableError as err:
            assert err.reason is not UnreachableReason.INSIDE_BASE_COLUMN, f"{position}: {err}"


def _free_geometry(arm):
    """The arm's geometry with every joint free over a full turn: reach only, no limits."""
    return dataclasses.replace(arm.geometry, lower=(-math.pi,) * 5, upper=(math.pi,) * 5)


@pytest.fixture(scope="module")
def limit_grid(arm):
    """In-plane targets over a grid in front of and below the arm, with the free solutions.

    Returns [(X, free solutions (k, 5) or None when beyond reach)].
    """
    free = _free_geometry(arm)
    out = []
    for x in np.linspace(0.08, 0.6, 14):
        for z in np.linspace(-0.4, 0.6, 21):
            for pitch in (0.0, -0.5, 0.5, 1.0, -1.0, math.pi / 2, -math.pi / 2, math.pi):
                X = pitch_roll_target((x, 0.3 * x, z), pitch, 0.2)
                try:
                    out.append((X, solve_ik(free, X).q))
                except UnreachableError as err:
                    assert err.reason is UnreachableReason.BEYOND_REACH
                    out.append((X, None))
    return out


def test_joint_limits_reason(arm, limit_grid):
    """Within reach, but every branch needs a joint outside its limits (targets found by search)."""
    lo, hi = arm.lower, arm.upper
    found = [
        X
        for X, free in limit_grid
        if free is not None and all(limits_alias(s, lo, hi) is None for s in free)
    ]
    assert len(found) >= 20, "the search found too few joint-limited targets"
    for X in found[:: max(1, len(found) // 40)]:
        err = _assert_unreachable(arm, X, UnreachableReason.JOINT_LIMITS)
        assert "branch" in str(err)
    # The example: straight below the shoulder, far below the table.
    X = pitch_roll_target((0.08, 0.0, -0.28), 0.0, 0.0)
    _assert_unreachable(arm, X, UnreachableReason.JOINT_LIMITS)


def test_limits_filter_matches_an_independent_one(arm, limit_grid):
    """arm.ik = the limit-free solutions that have a representative inside the limits."""
    lo, hi = arm.lower, arm.upper
    for X, free in limit_grid:
        if free is None:
            _assert_unreachable(arm, X, UnreachableReason.BEYOND_REACH)
            continue
        expected = [a for a in (limits_alias(s, lo, hi) for s in free) if a is not None]
        if not expected:
            continue  # test_joint_limits_reason
        got = arm.ik(X)
        assert same_solution_set(got, np.array(expected), tol=1e-9), f"{X}\n{got}\n{expected}"


@pytest.mark.parametrize("where", [(0, 3), (1, 3), (2, 3), (0, 0), (1, 2), (2, 1)])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_target_raises_value_error(arm, where, bad):
    X = pitch_roll_target((0.3, 0.1, 0.2), 0.3, 0.0)
    X[where] = bad
    with pytest.raises(ValueError, match="NaN or infinity"):
        arm.ik(X)
    with pytest.raises(ValueError):
        arm.solve_ik(X, q_ref=np.zeros(5))


def test_a_huge_finite_target_is_beyond_reach_not_non_finite(arm):
    """The finiteness check sums the entries; 1e308 + 1e308 overflows, yet nothing is NaN."""
    X = pitch_roll_target((1e308, 1e308, 0.0), 0.0, 0.0)
    with pytest.raises(UnreachableError) as info:
        arm.ik(X)
    assert info.value.reason is UnreachableReason.BEYOND_REACH


def test_non_finite_rows_of_a_batch_are_invalid_and_do_not_spoil_the_others(arm, random_configs):
    """ik_batch documents NaN-filled invalid entries (it does not raise per row)."""
    _, X = random_configs
    clean = X[:50].copy()
    dirty = clean.copy()
    dirty[3, 0, 3] = math.nan
    dirty[7, 1, 1] = math.inf
    sols_c, valid_c = arm.ik_batch(clean)
    sols_d, valid_d = arm.ik_batch(dirty)
    assert not valid_d[[3, 7]].any()
    assert np.all(np.isnan(sols_d[[3, 7]]))
    others = np.setdiff1d(np.arange(50), [3, 7])
    np.testing.assert_array_equal(valid_d[others], valid_c[others])
    np.testing.assert_array_equal(sols_d[others], sols_c[others])


@pytest.mark.parametrize("shape", [(3, 3), (4, 4, 1), (16,), (3, 4)])
def test_ik_rejects_bad_shapes(arm, shape):
    with pytest.raises(ValueError):
        arm.ik(np.zeros(shape))


@pytest.mark.parametrize("shape", [(4, 4), (2, 3, 4), (2, 4, 4, 1)])
def test_ik_batch_rejects_bad_shapes(arm, shape):
    with pytest.raises(ValueError):
        arm.ik_batch(np.zeros(shape))


# ------------------------------------------------------------------------ orientation projection


@pytest.fixture(scope="module")
def projection_bases(arm, random_configs):
    """(q, X) of 40 in-plane random targets well away from the waist axis."""
    q, X = random_configs
    far = np.flatnonzero(np.hypot(X[:, 0, 3], X[:, 1, 3]) > 0.12)[:40]
    return q[far], X[far]


def _tilt_out_of_plane(X: np.ndarray, angle: float) -> np.ndarray:
    """X with its approach tilted out of the arm plane by exactly `angle`.

    The rotation axis lies in the arm plane, perpendicular to the approach: the nearest reachable
    orientation is then X's own, at geodesic distance exactly `angle`.
    """
    approach, normal = X[:3, 2], arm_plane_normal(X[:3, 3])
    axis = np.cross(approach, normal)
    out = X.copy()
    out[:3, :3] = rot_axis(axis, angle) @ X[:3, :3]
    return out


PROJECTION_ANGLES = [1e-9, 1e-7, 1e-5, 1e-3, 0.05, 0.3]


@pytest.mark.parametrize("angle", PROJECTION_ANGLES)
def test_projection_of_an_out_of_plane_tilt_single(arm, projection_bases, angle):
    q, X = projection_bases
    for q0, X0 in zip(q, X, strict=True):
        target = _tilt_out_of_plane(X0, angle)
        sol = arm.solve_ik(target)
        reached = arm.fk(sol.q)
        dp, _ = pose_errors(reached, np.broadcast_to(target, reached.shape))
        assert dp <= POS_TOL, f"q = {q0.tolist()}: position moved {dp:.3g} m"
        achieved = geodesic(
            reached[:, :3, :3], np.broadcast_to(target[:3, :3], (len(reached), 3, 3))
        )
        # The reachable optimum is X0's orientation, exactly `angle` away.
        np.testing.assert_allclose(achieved, angle, rtol=0, atol=1e-9)
        assert nearest_diff(sol.q, q0) < GEN_TOL
        r = sol.orientation_residual
        assert 0.0 < r <= angle + 1e-9, f"q = {q0.tolist()}: residual {r!r} for a tilt of {angle}"
        assert abs(r - achieved.min()) <= 1e-9, f"residual {r!r} but the solution is {achieved} off"


@pytest.mark.parametrize("angle", PROJECTION_ANGLES)
def test_projection_of_an_out_of_plane_tilt_batch(arm, projection_bases, angle):
    q, X = projection_bases
    targets = np.array([_tilt_out_of_plane(X0, angle) for X0 in X])
    sols, valid, residual = arm.ik_batch_residual(targets)
    for i, q0 in enumerate(q):
        Q = sols[i][valid[i]]
        reached = arm.fk(Q)
        dp, _ = pose_errors(reached, np.broadcast_to(targets[i], reached.shape))
        assert dp <= POS_TOL, f"q = {q0.tolist()}: position moved {dp:.3g} m"
        achieved = geodesic(reached[:, :3, :3], np.broadcast_to(targets[i, :3, :3], (len(Q), 3, 3)))
        np.testing.assert_allclose(achieved, angle, rtol=0, atol=1e-9)
        assert nearest_diff(Q, q0) < GEN_TOL
        r = residual[i]
        assert 0.0 < r <= angle + 1e-9, f"q = {q0.tolist()}: batch residual {r!r} for {angle}"


@pytest.mark.parametrize("angle", [1e-6, 1e-3, 0.1])
def test_projection_of_a_rotation_about_the_tool_x_axis(arm, angle):
    """With roll 0 the tool x axis lies in the arm plane: rotating about it tilts the approach."""
    for position, pitch in [
        ((0.35, 0.1, 0.05), 0.0),
        ((0.2, -0.3, 0.3), 0.7),
        ((-0.3, 0.2, 0.4), -0.4),
    ]:
        base = pitch_roll_target(position, pitch, 0.0)
        target = base.copy()
        target[:3, :3] = base[:3, :3] @ rot_axis(np.array([1.0, 0, 0]), angle)
        sol = arm.solve_ik(target)
        reached = arm.fk(sol.q)
        dp, _ = pose_errors(reached, np.broadcast_to(target, reached.shape))
        assert dp <= POS_TOL
        np.testing.assert_allclose(geodesic(reached[:, :3, :3], target[:3, :3]), angle, atol=1e-9)
        assert 0.0 < sol.orientation_residual <= angle + 1e-9


def test_in_plane_rotations_have_zero_residual(arm, projection_bases):
    """Rotating about the arm-plane normal (pitch) or the approach (roll) stays reachable."""
    _, X = projection_bases
    checked = 0
    for X0 in X:
        for axis in (arm_plane_normal(X0[:3, 3]), X0[:3, 2]):
            target = X0.copy()
            target[:3, :3] = rot_axis(axis, 0.05) @ X0[:3, :3]
            try:
                sol = arm.solve_ik(target)
            except UnreachableError:
                continue
            assert sol.orientation_residual <= 1e-12
            reached = arm.fk(sol.q)
            dp, dr = pose_errors(reached, np.broadcast_to(target, reached.shape))
            assert dp <= POS_TOL and dr <= ROT_TOL
            _, valid, residual = arm.ik_batch_residual(target[None])
            assert valid.any()
            assert residual[0] <= 1e-12, f"batch residual {residual[0]!r} for an in-plane target"
            checked += 1
    assert checked >= 40


@pytest.mark.parametrize("angle", [1e-3, 0.05, 0.3, 1.0, 2.0])
def test_projection_is_locally_optimal_and_bounded(arm, projection_bases, angle):
    """Random rotations: residual ≤ angle, ≥ the approach's tilt out of the plane, and no small
    change of pitch (θ4) or roll (θ5) brings the orientation closer to the target."""
    q, X = projection_bases
    rng = np.random.default_rng(int(angle * 1000) + 7)
    steps = [(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1) if (a, b) != (0, 0)]
    for q0, X0 in zip(q, X, strict=True):
        target = X0.copy()
        target[:3, :3] = rot_axis(rng.normal(size=3), angle) @ X0[:3, :3]
        try:
            sol = arm.solve_ik(target)
        except UnreachableError:
            continue  # a large rotation can move the wrist centre out of reach or limits
        r = sol.orientation_residual
        assert r <= angle + 1e-9, f"q = {q0.tolist()}: residual {r!r} > applied {angle}"
        tilt = math.asin(min(1.0, abs(arm_plane_normal(target[:3, 3]) @ target[:3, 2])))
        assert r >= tilt - 1e-9, f"residual {r!r} below the approach's tilt {tilt!r}"
        for row in sol.q:
            best = float(geodesic(arm.fk(row)[:3, :3], target[:3, :3]))
            assert abs(best - r) <= 1e-9, f"residual {r!r}, reached {best!r}"
            for h in (1e-3, 1e-5):
                for a, b in steps:
                    moved = row.copy()
                    moved[3] += a * h
                    moved[4] += b * h
                    near = float(geodesic(arm.fk(moved)[:3, :3], target[:3, :3]))
                    assert near >= best - 1e-12, (
                        f"q = {row.tolist()}: moving pitch/roll by ({a * h}, {b * h}) gets "
                        f"{near!r} < {best!r} rad from the target"
                    )


# --------------------------------------------------------------------------------- properties


@HYPOTHESIS
@given(q=configs_within(_ARM.lower, _ARM.upper))
def test_property_fk_ik_round_trip_on_every_branch(q):
    g = _ARM.geometry
    X = _ARM.fk(q)
    assume(not tip_inside_column(X, g.column_radius, g.column_height))
    sol = _ARM.solve_ik(X)
    Q = sol.q
    assert np.all(np.isfinite(Q))
    assert np.all(_ARM.lower <= Q) and np.all(_ARM.upper >= Q)
    dp, dr = pose_errors(_ARM.fk(Q), np.broadcast_to(X, (len(Q), 4, 4)))
    assert dp <= POS_TOL and dr <= ROT_TOL
    on_axis = math.hypot(X[0, 3], X[1, 3]) < 1e-9 and math.hypot(X[0, 2], X[1, 2]) < 1e-9
    # At the stretched arm θ3 is fixed by the target only to ≈1e-7 rad (cos θ3 ≈ 1): there the
    # generating configuration is found to within |θ3| more (the IK snaps |θ3| < 1.4e-7 to 0).
    gen_tol = GEN_TOL + (abs(q[2]) if abs(q[2]) < 2e-7 else 0.0)
    if not on_axis:  # there θ1 is free and any θ1 is an answer
        assert nearest_diff(Q, q) < gen_tol
    sols, valid = _ARM.ik_batch(X[None])
    B = sols[0][valid[0]]
    assert len(B) >= 1 and np.all(np.isfinite(B))
    dp, dr = pose_errors(_ARM.fk(B), np.broadcast_to(X, (len(B), 4, 4)))
    assert dp <= POS_TOL and dr <= ROT_TOL
    if not on_axis:
        assert nearest_diff(B, q) < gen_tol


def test_pitch_roll_target_is_its_product_of_rotations() -> None:
    """The written-out R against RotZ(θ1)·RotX(−90°)·RotZ(pitch)·RotX(−90°)·RotZ(roll)."""
    from cellctl.geometry import rot_x, rot_z

    rng = np.random.default_rng(7)
    for k in range(500):
        p = rng.uniform(-0.6, 0.6, 3)
        if k % 10 == 0:
            p[:2] = 0.0  # on the waist axis: θ1 = 0
        pitch, roll = rng.uniform(-4.0, 4.0, 2)
        theta1 = math.atan2(p[1], p[0])
        R = rot_z(theta1) @ rot_x(-math.pi / 2) @ rot_z(pitch) @ rot_x(-math.pi / 2) @ rot_z(roll)
        X = pitch_roll_target(p, pitch, roll)
        np.testing.assert_allclose(X[:3, :3], R, atol=1e-15)
        np.testing.assert_array_equal(X[:3, 3], p)
        np.testing.assert_array_equal(X[3], [0.0, 0.0, 0.0, 1.0])
