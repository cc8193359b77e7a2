"""SetpointStream: the joint limits hold on any target, a rest-to-rest move is time-optimal and
finishes exactly, the setpoint never jumps, and a feasible moving target is followed."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from cellctl.errors import CellctlError
from cellctl.planning.setpoints import SetpointStream, StreamResult
from cellctl.robots import Arm

Q0 = np.array([0.0, -1.0, 1.2, -0.2, 0.0])  # [rad]
RATES = [1000.0, 10_000.0]


class Limits:
    def __init__(self, robot_file: dict[str, Any]) -> None:
        joints = robot_file["joint"]
        self.v = np.array([j["max_velocity"] for j in joints])
        self.a = np.array([j["max_acceleration"] for j in joints])
        self.j = np.array([j["max_jerk"] for j in joints])


@pytest.fixture(scope="module")
def limits(robot_file: dict[str, Any]) -> Limits:
    return Limits(robot_file)


def stream(limits: Limits, rate_hz: float, q0: np.ndarray = Q0) -> SetpointStream:
    return SetpointStream(
        q0, dt=1.0 / rate_hz, max_velocity=limits.v, max_acceleration=limits.a, max_jerk=limits.j
    )


def run_to(s: SetpointStream, target: np.ndarray, seconds: float) -> dict[str, Any]:
    n = round(seconds / s.dt)
    q, v, a = np.empty((n, 5)), np.empty((n, 5)), np.empty((n, 5))
    results = []
    for k in range(n):
        sp = s.update(target)
        q[k], v[k], a[k] = sp.q, sp.v, sp.a
        results.append(sp.result)
    return {"q": q, "v": v, "a": a, "result": results}


def rest_to_rest_time(d: float, v: float, a: float, j: float) -> float:
    """Time-optimal rest-to-rest duration of a move d under v, a, j limits when it cruises at v
    and reaches a on the way: T = d/v + v/a + a/j (valid for v ≥ a²/j, d ≥ v·(v/a + a/j))."""
    assert v >= a * a / j and d >= v * (v / a + a / j)
    return d / v + v / a + a / j


@pytest.mark.parametrize("rate_hz", RATES)
def test_far_step_respects_every_limit_and_finishes_on_target(
    limits: Limits, arm: Arm, rate_hz: float
) -> None:
    target = Q0 + np.array([2.5, -2.0, -2.2, 1.5, -3.0])
    assert arm.within_limits(target)
    s = stream(limits, rate_hz)
    dt = s.dt
    run = run_to(s, target, 2.0)
    v, a = np.abs(run["v"]), np.abs(run["a"])
    assert np.all(v <= limits.v * (1 + 1e-9))
    assert np.all(a <= limits.a * (1 + 1e-6))
    a_all = np.vstack([np.zeros(5), run["a"]])  # from rest
    jerk = np.abs(np.diff(a_all, axis=0)) / dt
    assert np.all(jerk <= limits.j * (1 + 1e-3))
    # The reported state is consistent: q̇ and q̈ are what the positions and velocities do.
    q_all = np.vstack([Q0, run["q"]])
    assert np.all(np.abs(np.diff(q_all, axis=0)) <= limits.v * dt * (1 + 1e-9))
    # Time-optimal for the slowest joint (it uses its whole range of limits); the others are
    # synchronized to arrive with it. rest_to_rest_time assumes the velocity limit is reached,
    # true of the big joints' moves here; the wrist joints' moves are shorter in time.
    times = [
        rest_to_rest_time(abs(target[j] - Q0[j]), limits.v[j], limits.a[j], limits.j[j])
        for j in range(3)
    ]
    slowest = int(np.argmax(times))
    assert v.max(axis=0)[slowest] >= limits.v[slowest] * (1 - 1e-9) or a.max(axis=0)[
        slowest
    ] >= limits.a[slowest] * (1 - 1e-6)
    # It arrives exactly, at rest, and says so from then on.
    finished = [r == StreamResult.FINISHED for r in run["result"]]
    first = finished.index(True)
    assert all(finished[first:])
    assert not any(finished[:first])
    np.testing.assert_allclose(
        run["q"][first:], np.broadcast_to(target, run["q"][first:].shape), rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(run["v"][-1], 0.0, atol=1e-12)
    np.testing.assert_allclose(run["a"][-1], 0.0, atol=1e-12)
    # Every joint arrives together, at the slowest joint's time-optimal time.
    arrival = []
    for jnt in range(5):
        moving = np.nonzero(np.abs(run["q"][:, jnt] - target[jnt]) > 1e-12)[0]
        arrival.append((moving.max() + 1) * dt)
        assert abs(arrival[-1] - max(times)) <= 2 * dt, (jnt, arrival[-1], max(times))
    assert abs((first + 1) * dt - max(arrival)) <= 2 * dt


@pytest.mark.parametrize("rate_hz", RATES)
def test_a_new_random_target_every_tick_never_makes_the_setpoint_jump(
    limits: Limits, arm: Arm, rate_hz: float
) -> None:
    rng = np.random.default_rng(11)
    s = stream(limits, rate_hz)
    dt = s.dt
    target = Q0.copy()
    q_prev, a_prev = Q0.copy(), np.zeros(5)
    n = round(1.0 / dt)
    moved = np.zeros(5)
    for _ in range(n):
        target = np.clip(target + rng.normal(0.0, 0.05, 5), arm.lower, arm.upper)
        sp = s.update(target)
        assert np.all(np.abs(sp.q - q_prev) <= limits.v * dt * (1 + 1e-9))
        assert np.all(np.abs(sp.v) <= limits.v * (1 + 1e-9))
        assert np.all(np.abs(sp.a) <= limits.a * (1 + 1e-6))
        assert np.all(np.abs(sp.a - a_prev) <= limits.j * dt * (1 + 1e-3))
        moved = np.maximum(moved, np.abs(sp.q - Q0))
        q_prev, a_prev = sp.q, sp.a
    assert np.all(moved > 0.05)  # it did chase the target


@pytest.mark.parametrize("rate_hz", RATES)
def test_a_target_that_jumps_mid_move_is_joined_smoothly(limits: Limits, rate_hz: float) -> None:
    """Reverse the target halfway through a fast move: the velocity turns round within the
    acceleration and jerk limits, the position never jumps."""
    s = stream(limits, rate_hz)
    dt = s.dt
    first = run_to(s, Q0 + 1.5, 0.15)
    assert np.all(np.abs(first["v"][-1]) > 1.0)  # mid move, fast
    back = run_to(s, Q0, 2.0)
    q = np.vstack([first["q"], back["q"]])
    a = np.vstack([np.zeros(5), first["a"], back["a"]])
    assert np.all(np.abs(np.diff(q, axis=0)) <= limits.v * dt * (1 + 1e-9))
    assert np.all(np.abs(a) <= limits.a * (1 + 1e-6))
    assert np.all(np.abs(np.diff(a, axis=0)) <= limits.j * dt * (1 + 1e-3))
    assert back["result"][-1] == StreamResult.FINISHED
    np.testing.assert_allclose(back["q"][-1], Q0, atol=1e-12)


def moving_target(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q0 + A·(1 − cos ωt)²/4 at 1 Hz with its exact q̇ and q̈: starts at rest, zero acceleration."""
    amplitude = np.array([0.15, 0.15, 0.15, 0.3, 0.6])
    w = 2.0 * math.pi
    c, s = math.cos(w * t), math.sin(w * t)
    u = 1.0 - c
    return (
        Q0 + amplitude * u * u / 4.0,
        amplitude * u * w * s / 2.0,
        amplitude * w * w * (s * s + u * c) / 2.0,
    )


def test_the_moving_target_is_well_inside_the_limits(limits: Limits) -> None:
    """The premise of the following test: the target uses < 70 % of any limit."""
    t = np.linspace(0.0, 1.0, 20_001)
    q, v, a = (np.array(x) for x in zip(*(moving_target(tk) for tk in t), strict=True))
    jerk = np.diff(a, axis=0) / (t[1] - t[0])
    np.testing.assert_allclose(np.gradient(q, t, axis=0), v, atol=1e-5)
    np.testing.assert_allclose(np.gradient(v, t, axis=0), a, atol=1e-3)
    assert np.all(np.abs(v).max(axis=0) < 0.2 * limits.v)
    assert np.all(np.abs(a).max(axis=0) < 0.7 * limits.a)
    assert np.all(np.abs(jerk).max(axis=0) < 0.3 * limits.j)


@pytest.mark.parametrize("rate_hz", RATES)
def test_a_feasible_moving_target_given_with_its_velocity_and_acceleration_is_followed(
    limits: Limits, rate_hz: float
) -> None:
    """The stream starts on the target (at rest) and is handed the target's exact q, q̇, q̈ every
    tick; the target never needs more than 70 % of any limit. The setpoint should stay on it.

    It does not (found while writing this test): at 1 kHz it trails by 3 mrad (13 mrad on the
    tool roll) from t ≈ 0.08 s on; at 10 kHz it tracks to 2e-5 rad until t ≈ 0.33 s, when ruckig
    plans a 0.38 s profile to the next target state instead of a one-tick one, and the waist,
    shoulder and elbow setpoints fall up to 0.09 rad (5°) behind the target."""
    s = stream(limits, rate_hz)
    dt = s.dt
    worst = np.zeros(5)
    for k in range(round(1.0 / dt)):
        q, v, a = moving_target((k + 1) * dt)
        sp = s.update(q, v, a)
        worst = np.maximum(worst, np.abs(sp.q - q))
    assert np.all(worst < 1e-3), f"setpoint − target up to {worst} rad"


def test_a_target_beyond_the_limits_is_held_to_them_and_flagged(limits: Limits) -> None:
    """Target velocity and acceleration are previews (a sensor-driven target is noisy): the
    stream holds them to the limits, says so in the setpoint, and never leaves its limits."""
    s = stream(limits, 1000.0)
    for _ in range(50):
        sp = s.update(Q0 + 0.1, 1.5 * limits.v, 2.0 * limits.a)
        assert sp.limited
        assert np.all(np.abs(sp.v) <= limits.v * (1 + 1e-9))
        assert np.all(np.abs(sp.a) <= limits.a * (1 + 1e-6))
    assert not s.update(Q0 + 0.1).limited


def test_a_non_finite_target_raises_the_package_error(limits: Limits) -> None:
    """Malformed input never reaches ruckig: a CellctlError the CLI reports cleanly."""
    s = stream(limits, 1000.0)
    with pytest.raises(CellctlError, match="not finite"):
        s.update(Q0 + np.array([np.nan, 0, 0, 0, 0]))


def test_a_target_stepping_at_a_sensor_rate_is_followed_without_amplifying_its_steps(
    limits: Limits,
) -> None:
    """A target computed from 120 Hz sensor samples steps (here 1e-5 rad every 8 ticks) on a
    smooth motion; its finite-difference derivatives jump. The setpoint stays within a few
    times the step of the smooth motion — re-planning onto such a target once amplified the
    steps a thousandfold."""
    dt, rng = 1e-3, np.random.default_rng(0)
    amplitude = np.array([0.1, 0.1, 0.1, 0.1, 0.0])
    w = 2 * math.pi / 4

    def smooth(t: float) -> np.ndarray:
        return Q0 + amplitude * np.sin(w * t)

    steps = np.zeros(5)
    targets = []
    for k in range(4002):
        if k % 8 == 0:
            steps = rng.normal(scale=1e-5, size=5)
        targets.append(smooth(k * dt) + steps)
    s = stream(limits, 1000.0)
    worst = np.zeros(5)
    for k in range(1, 4000):
        v = (targets[k + 1] - targets[k - 1]) / (2 * dt)
        a = (targets[k + 1] - 2 * targets[k] + targets[k - 1]) / dt**2
        sp = s.update(targets[k], v, a)
        if k > 1000:  # past the start from rest
            worst = np.maximum(worst, np.abs(sp.q - smooth(k * dt)))
    assert np.all(worst < 2e-4), worst


@pytest.mark.parametrize("rate_hz", RATES)
def test_stop_brings_a_moving_stream_to_rest_within_the_limits(
    limits: Limits, rate_hz: float
) -> None:
    s = stream(limits, rate_hz)
    target = Q0 + np.array([1.5, -0.8, 0.9, 1.0, -2.0])
    for _ in range(round(0.3 * rate_hz)):  # mid-move, well under way
        moving = s.update(target)
    assert np.max(np.abs(moving.v)) > 0.2  # rad/s: genuinely moving when stopped
    v_prev, a_prev = moving.v, moving.a
    ticks = 0
    while True:
        point = s.stop()
        ticks += 1
        assert np.all(np.abs(point.v) <= limits.v + 1e-9)
        assert np.all(np.abs(point.a) <= limits.a + 1e-6)
        assert np.all(np.abs(point.v - v_prev) <= limits.a * s.dt * 1.0001 + 1e-12)
        assert np.all(np.abs(point.a - a_prev) <= limits.j * s.dt * 1.0001 + 1e-9)
        v_prev, a_prev = point.v, point.a
        if point.result is StreamResult.FINISHED:
            break
        assert ticks < 5 * rate_hz, "the stop never finished"
    assert np.max(np.abs(point.v)) < 1e-9
    # The stop is quick: no slower than turning each joint's acceleration round to full braking
    # (the speed still growing meanwhile), braking at the limit, and ramping out.
    a0, v0 = np.abs(moving.a), np.abs(moving.v) + moving.a**2 / (2 * limits.j)
    bound = np.max((a0 + limits.a) / limits.j + v0 / limits.a + limits.a / limits.j)
    assert ticks * s.dt <= bound + 2 * s.dt
    held = s.stop()
    np.testing.assert_allclose(held.q, point.q, atol=1e-12)  # and it holds where it stopped
