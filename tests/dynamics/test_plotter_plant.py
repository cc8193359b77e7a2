"""The XY plotter plant: follows its programs closely but not exactly, sticks at reversals,
turns the rotation stage, reports saturation, and is cheap enough for a 1 kHz device loop."""

from __future__ import annotations

import dataclasses
import math
import statistics
import time

import numpy as np
import pytest

from cellctl.dynamics.plotter import (
    AxisServo,
    PlotterAxis,
    PlotterConfig,
    PlotterPlant,
    PlotterStep,
    _PaletteReference,
)
from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.planning.palette_motion import PaletteMotion

DT = 1e-3  # [s]


def run(plant: PlotterPlant, seconds: float) -> list[PlotterStep]:
    return [plant.step() for _ in range(round(seconds / DT))]


def xy_errors(steps: list[PlotterStep]) -> Array:
    """(N,) [m] |programmed − true| of the palette origin."""
    return np.array([math.hypot(s.error[0], s.error[1]) for s in steps])


def frictionless(axis: PlotterAxis) -> PlotterAxis:
    return PlotterAxis(
        model=axis.model.without("stribeck"), servo=dataclasses.replace(axis.servo, coulomb=0.0)
    )


@pytest.mark.parametrize("kind", PaletteMotion.KINDS)
def test_the_programmed_pose_is_the_palette_motion_and_its_derivatives_are_exact(
    kind: str,
) -> None:
    motion = PaletteMotion(kind=kind, turn_rate=0.3)
    plant = PlotterPlant(motion)
    for s in run(plant, 0.5):
        np.testing.assert_allclose(s.X_WP_programmed, motion.X_WP(s.t), rtol=0, atol=1e-15)
    ref, h = _PaletteReference(motion), 1e-4
    for t in np.linspace(0.0, 20.0, 37):
        r, before, after = ref.at(t), ref.at(t - h), ref.at(t + h)
        for i in range(3):  # position → velocity → acceleration by central differences
            assert r[3 + i] == pytest.approx((after[i] - before[i]) / (2 * h), abs=1e-8)
            assert r[6 + i] == pytest.approx((after[3 + i] - before[3 + i]) / (2 * h), abs=1e-7)


@pytest.mark.parametrize("kind", ["line", "arc", "walk"])
def test_it_follows_the_program_closely_but_not_exactly(kind: str) -> None:
    motion = PaletteMotion(kind=kind)
    steps = run(PlotterPlant(motion, PlotterConfig(rotation_stage=False)), 8.0)
    e = xy_errors(steps)
    rms = float(np.sqrt(np.mean(e**2)))
    assert e.max() < 0.15e-3, f"max tracking error {e.max() * 1e6:.1f} µm"
    assert rms > 10e-6, f"rms {rms * 1e6:.2f} µm: the real axes should lag a little"
    assert not any(s.saturated for s in steps)
    X = steps[-1].X_WP  # a rigid planar pose: no tilt, no lift
    np.testing.assert_allclose(X[:3, :3] @ X[:3, :3].T, np.eye(3), atol=1e-12)
    assert X[2, 3] == 0.0 and X[2, 2] == 1.0


def test_friction_makes_it_stick_at_reversals_and_lag_while_moving() -> None:
    motion = PaletteMotion(kind="line", heading=0.0)  # x alone goes back and forth
    w = motion.speed / motion.extent  # [rad/s] of the back-and-forth
    seconds = 2 * (2 * math.pi / w)  # two periods: four reversals
    real = PlotterPlant(motion, PlotterConfig(rotation_stage=False))
    steps, stuck = [], []
    for _ in range(round(seconds / DT)):
        steps.append(real.step())
        stuck.append(real.states[0].stuck)
    t = np.array([s.t for s in steps])
    ex = np.abs([s.error[0] for s in steps])
    reversal = np.abs(np.cos(w * t)) < 0.05
    cruise = np.abs(np.cos(w * t)) > 0.9
    # A flat spot at every reversal: the x axis held by static friction for tens of ms.
    runs = [len(r) for r in "".join("s" if s else "." for s in stuck).split(".") if r]
    assert len(runs) == 4 and min(runs) >= 20, runs
    assert ex[reversal].max() > 1.2 * ex[cruise].mean()
    assert 10e-6 < ex[cruise].mean() < 100e-6  # the uncompensated Coulomb lag, fc/2 / kp

    config = PlotterConfig(rotation_stage=False)
    ideal = PlotterPlant(motion, dataclasses.replace(config, x=frictionless(config.x)))
    ex_ideal = np.abs([s.error[0] for s in run(ideal, seconds)])
    assert ex_ideal.max() < 3e-6
    assert ex.max() > 10 * ex_ideal.max()


def test_the_rotation_stage_follows_the_turn() -> None:
    motion = PaletteMotion(kind="arc", turn_rate=0.4, turn_amplitude=math.radians(20))
    steps = run(PlotterPlant(motion), 10.0)
    e_theta = np.abs([s.error[2] for s in steps])
    assert e_theta.max() < math.radians(0.05)
    assert e_theta.mean() > 1e-6  # not exact either
    angles = [math.atan2(s.X_WP[1, 0], s.X_WP[0, 0]) for s in steps]
    assert max(angles) == pytest.approx(math.radians(20), abs=math.radians(0.1))
    assert xy_errors(steps).max() < 0.15e-3


def test_without_a_stage_the_palette_does_not_turn_and_a_turning_program_is_refused() -> None:
    config = PlotterConfig(rotation_stage=False)
    assert len(config.axes) == 2
    with pytest.raises(ConfigError, match="no rotation stage"):
        PlotterPlant(PaletteMotion(turn_rate=0.2), config)
    s = run(PlotterPlant(PaletteMotion(kind="arc"), config), 0.2)[-1]
    np.testing.assert_array_equal(s.X_WP[:3, :3], np.eye(3))
    assert s.error[2] == 0.0 and s.command[2] == 0.0


class _Program:
    """A pose program that is not a PaletteMotion: only X_WP(t)."""

    def __init__(self, motion: PaletteMotion) -> None:
        self.motion = motion

    def X_WP(self, t: float) -> Array:
        return self.motion.X_WP(t)


def test_any_pose_program_is_followed_like_the_palette_motion() -> None:
    motion = PaletteMotion(kind="walk", turn_rate=0.3, seed=4)
    exact, sampled = PlotterPlant(motion), PlotterPlant(_Program(motion))
    for a, b in zip(run(exact, 3.0), run(sampled, 3.0), strict=True):
        np.testing.assert_allclose(a.X_WP_programmed, b.X_WP_programmed, atol=1e-15)
        np.testing.assert_allclose(a.X_WP, b.X_WP, atol=1e-5)  # stick-slip amplifies O(h²)


def test_a_weak_drive_saturates_and_says_so() -> None:
    config = PlotterConfig(rotation_stage=False)
    weak = dataclasses.replace(config.x, servo=dataclasses.replace(config.x.servo, u_max=1.0))
    steps = run(PlotterPlant(PaletteMotion(heading=0.0), dataclasses.replace(config, x=weak)), 3)
    assert any(s.saturated for s in steps)
    assert max(abs(s.command[0]) for s in steps) == 1.0
    assert xy_errors(steps).max() > 1e-3  # 1 N cannot even break the axis away in time


def test_reset_repeats_the_run_exactly() -> None:
    plant = PlotterPlant(PaletteMotion(kind="arc", turn_rate=0.3), t0=1.5)
    first = run(plant, 0.3)
    plant.reset(1.5)
    assert plant.t == 1.5
    again = run(plant, 0.3)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.X_WP, b.X_WP)
        assert a.t == b.t
    np.testing.assert_array_equal(plant.X_WP(), again[-1].X_WP)


@pytest.mark.parametrize(
    ("field", "value"),
    [("inertia", 0.0), ("viscous", -1.0), ("bandwidth_hz", math.nan), ("u_max", 0.0)],
)
def test_a_bad_servo_setting_is_named(field: str, value: float) -> None:
    with pytest.raises(ConfigError, match=f"AxisServo.{field}"):
        AxisServo(**{"inertia": 1.0, field: value})


def test_a_step_is_cheap_enough_for_a_1khz_device(capsys: pytest.CaptureFixture[str]) -> None:
    plant = PlotterPlant(PaletteMotion(kind="walk", turn_rate=0.3))
    run(plant, 0.2)  # warm up
    per_step = []
    for _ in range(7):
        start = time.perf_counter()
        run(plant, 0.5)
        per_step.append((time.perf_counter() - start) / 500)
    median = statistics.median(per_step)
    with capsys.disabled():
        print(f"\n[plotter] x, y, θ with friction, walk program: {median * 1e6:.1f} µs per step")
    assert median < 150e-6  # loose: the cores are shared; the budget is 50 µs


def test_a_program_changed_while_moving_is_blended_into_without_a_jump() -> None:
    from cellctl.planning.motion_switch import BLEND_S, SwitchedMotion

    arc = PaletteMotion(kind="arc", speed=0.05, extent=0.04, turn_rate=0.5)
    line = PaletteMotion(kind="line", speed=0.05, extent=0.03, turn_rate=0.5)
    plant = PlotterPlant(arc, PlotterConfig())
    steps = [plant.step() for _ in range(3000)]
    switched = SwitchedMotion(arc, line, at=plant.t)
    plant.set_program(switched)
    steps += [plant.step() for _ in range(round((BLEND_S + 2.0) / plant.config.dt))]
    programmed = np.array([s.X_WP_programmed[:2, 3] for s in steps])
    speed = np.linalg.norm(np.diff(programmed, axis=0), axis=1) / plant.config.dt
    assert speed.max() < 0.12  # [m/s] never more than about twice the programs' 0.05 m/s
    error = np.array([math.hypot(*s.error[:2]) for s in steps])
    assert error[3000:].max() < 3 * error[1000:3000].max()  # the servo keeps up through it
    # after the blend it is the line program, run from the change
    t_end = steps[-1].t
    np.testing.assert_allclose(programmed[-1], line.X_WP(t_end - switched.at)[:2, 3], atol=1e-9)


def test_the_blend_keeps_the_acceleration_continuous_at_both_ends() -> None:
    from cellctl.planning.motion_switch import BLEND_S, SwitchedMotion

    arc = PaletteMotion(kind="arc", speed=0.05, extent=0.04, turn_rate=0.5)
    still = PaletteMotion(kind="still")
    at = 3.0
    switched = SwitchedMotion(arc, still, at=at)
    h = 1e-3

    def acceleration(t: float) -> np.ndarray:
        p = [switched.X_WP(t + k * h)[:2, 3] for k in (-1, 0, 1)]
        return (p[2] - 2.0 * p[1] + p[0]) / h**2

    for edge in (at, at + BLEND_S):
        # one step of 4 h across the edge changes the acceleration no more than one step
        # beside it: no jump (a cubic smoothstep's ends jump by 6·|Δp|/T², here ≈ 0.1 m/s²)
        across = np.linalg.norm(acceleration(edge + 2 * h) - acceleration(edge - 2 * h))
        beside = np.linalg.norm(acceleration(edge - 2 * h) - acceleration(edge - 6 * h))
        assert across < 3.0 * beside + 2e-3, (edge, across, beside)
