"""Identification experiments on simulated axes: each fit recovers the axis it ran on.

The axes are the juggler's tilt axis (seed 000: inertia 0.0131 kg·m², gain 0.12753 N·m/V,
Coulomb +0.0156 / −0.0294 N·m) with linear or |v|^1.7 viscous friction, and a small pendulum
for the free decay; every encoder is 2π/4096 rad per count. Tolerances are the brief's 10 %.
"""

from __future__ import annotations

import math
import runpy
from pathlib import Path

import numpy as np
import pytest

from cellctl.cli import main as cellctl_main
from cellctl.effects import (
    AxisModel,
    Coulomb,
    CoulombAsymmetric,
    Deadzone,
    Delay,
    Effect,
    Gravity,
    TorqueSaturation,
    Viscous,
    ViscousPower,
)
from cellctl.identify.experiments import (
    ExperimentError,
    SimulatedAxis,
    fit_free_decay,
    fit_friction_curve,
    fit_inertia_friction,
    free_decay,
    pd_gains,
    run_names,
    save_runs,
    sine_excitation,
    steady_state_curve,
    step_sweep,
)
from cellctl.identify.runs import load_run

DT = 1e-3  # [s]
QUANTUM = 2 * math.pi / 4096  # [rad]
INERTIA, GAIN = 0.0131, 0.12753  # [kg·m²], [N·m/V]
FC_POS, FC_NEG, B = 0.0156, 0.0294, 0.0436  # [N·m], [N·m], [N·m·s/rad]
LEVELS = np.linspace(-1.7, 1.7, 14)  # [V]
EXAMPLE = Path(__file__).parents[2] / "docs" / "juggler_example.py"


def tilt(*effects: Effect) -> AxisModel:
    return AxisModel("tilt", "u", "q", INERTIA, GAIN, effects)


def close(value: float, truth: float, rel: float = 0.10) -> bool:
    return abs(value - truth) <= rel * abs(truth)


def test_the_simulated_encoder_floors_to_whole_counts() -> None:
    rig = SimulatedAxis(tilt(Viscous(b=B)), DT, QUANTUM)
    assert rig.reset(2.5 * QUANTUM) == pytest.approx(2 * QUANTUM)
    readings = [rig.step(1.0) for _ in range(200)]
    counts = np.array(readings) / QUANTUM
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert np.all(np.diff(readings) >= 0) and readings[-1] > 0.1


def test_step_sweep_recovers_asymmetric_coulomb_and_viscous() -> None:
    runs = step_sweep(
        SimulatedAxis(tilt(CoulombAsymmetric(FC_POS, FC_NEG), Viscous(b=B)), DT, QUANTUM),
        LEVELS,
        hold_s=2.5,
        kick=5.0,
    )
    assert len(runs) == LEVELS.size and all(len(r) == 2750 for r in runs)
    kicked = runs[-1].u
    assert kicked[0] == 5.0 and kicked[249] == 5.0 and kicked[250] == LEVELS[-1]
    curve = steady_state_curve(runs)
    np.testing.assert_array_equal(curve.levels, np.sort(LEVELS))
    fit = fit_friction_curve(*curve, GAIN)
    assert close(fit.positive.coulomb, FC_POS) and close(fit.negative.coulomb, FC_NEG)
    assert close(fit.positive.viscous, B) and close(fit.negative.viscous, B)
    coulomb, viscous = fit.effects()
    assert isinstance(coulomb, CoulombAsymmetric) and isinstance(viscous, Viscous)


def test_step_sweep_recovers_a_power_law_exponent() -> None:
    b, delta = 0.0328, 1.7
    rig = SimulatedAxis(
        tilt(CoulombAsymmetric(FC_POS, FC_NEG), ViscousPower(b, delta)), DT, QUANTUM
    )
    # 3 s: at 2.5 s the slowest level (+0.13 V, 0.13 rad/s, τ ≈ 0.8 s) had not settled (+35 %).
    curve = steady_state_curve(step_sweep(rig, LEVELS, hold_s=3.0, kick=5.0))
    fit = fit_friction_curve(*curve, GAIN, power=True)
    assert close(fit.positive.delta, delta) and fit.negative.delta == fit.positive.delta
    assert close(fit.positive.viscous, b) and close(fit.negative.viscous, b)
    assert close(fit.positive.coulomb, FC_POS) and close(fit.negative.coulomb, FC_NEG)
    # The straight-line fit of the report misreads the curve: its intercepts go negative.
    linear = fit_friction_curve(*curve, GAIN)
    assert linear.positive.coulomb < 0 and linear.positive.rms > 20 * fit.positive.rms
    with pytest.raises(ExperimentError, match="not a straight line"):
        linear.effects()
    _, velocity = fit.effects()
    assert isinstance(velocity, ViscousPower)


def test_sine_excitation_fits_inertia_and_friction_together() -> None:
    truth = tilt(CoulombAsymmetric(FC_POS, FC_NEG), Viscous(b=B))
    kp, kd = pd_gains(INERTIA, GAIN, 8.0)
    runs = sine_excitation(
        SimulatedAxis(truth, DT, QUANTUM), [0.5, 2.0, 5.0], 1.0, seconds_each=6.0, kp=kp, kd=kd
    )
    assert [len(r) for r in runs] == [6000] * 3
    # The recorded command is what drove the axis: replaying it open-loop reproduces q.
    replay = SimulatedAxis(truth, DT, QUANTUM)
    q = [replay.reset(0.0)] + [replay.step(float(u)) for u in runs[1].u[:-1]]
    np.testing.assert_allclose(q, runs[1].q, atol=1e-12)
    fit = fit_inertia_friction(runs, GAIN)
    assert close(fit.inertia, INERTIA)
    assert close(fit.fc_pos, FC_POS) and close(fit.fc_neg, FC_NEG)
    assert close(fit.b, B)


def test_the_experiments_name_their_runs_as_run_names_says() -> None:
    """`experiment` checks a folder for stale runs by these names: had it rebuilt them itself,
    a change of naming here would have let two experiments' runs mix unseen."""
    rig = SimulatedAxis(tilt(Viscous(b=B)), DT, QUANTUM)
    steps = step_sweep(rig, [-1.0, 0.0, 1.0], hold_s=0.02, kick=1.0, kick_s=0.0, name="step")
    assert [r.name for r in steps] == run_names("step", 3) == ["step_00", "step_01", "step_02"]
    sines = sine_excitation(rig, [1.0, 2.0], 0.1, seconds_each=0.05, kp=1.0, kd=0.0, name="s")
    assert [r.name for r in sines] == run_names("s", 2)


@pytest.mark.parametrize("fc", [0.0, 0.003])
def test_free_decay_fits_viscous_and_coulomb_on_a_pendulum(fc: float) -> None:
    b = 0.002  # [N·m·s/rad]
    effects: list[Effect] = [Gravity(mgl=0.2), Viscous(b=b)] + ([Coulomb(fc)] if fc else [])
    pendulum = AxisModel("pendulum", "u", "q", 0.01, 1.0, tuple(effects))
    run = free_decay(SimulatedAxis(pendulum, DT, QUANTUM), 1.0, 15.0)
    assert np.all(run.u == 0.0) and run.q[0] == pytest.approx(1.0, abs=QUANTUM)
    fit = fit_free_decay(run, pendulum)
    assert close(fit.b, b)
    if fc:
        assert close(fit.fc, fc)
    else:
        assert fit.fc < 0.05 * b * 4.5  # below 5 % of the viscous torque at the mean speed
    assert fit.swings >= 10 and np.all(np.diff(np.abs(fit.amplitudes[1:])) <= QUANTUM)


def test_free_decay_needs_a_restoring_load() -> None:
    axis = tilt(Viscous(b=B))
    run = free_decay(SimulatedAxis(axis, DT, QUANTUM), 1.0, 1.0)
    with pytest.raises(ExperimentError, match="no conservative effect"):
        fit_free_decay(run, axis)


def test_fits_refuse_what_they_cannot_use() -> None:
    with pytest.raises(ExperimentError, match="positive points"):
        fit_friction_curve([0.5, 1.0], [0.0, 0.0], GAIN)
    runs = step_sweep(SimulatedAxis(tilt(Viscous(b=B)), DT, QUANTUM), [1.0], hold_s=0.3, kick=2)
    with pytest.raises(ExperimentError, match="input changes"):
        steady_state_curve(runs, tail_s=0.4)
    with pytest.raises(ExperimentError, match="dt"):
        SimulatedAxis(tilt(), 0.0, QUANTUM)


TILT_TOML = """name = "tilt"
input = "volts"
coordinate = "theta"
inertia = 0.0131
gain = 0.12753

[[effect]]
kind = "coulomb_asymmetric"
fc_pos = 0.0156
fc_neg = 0.0294

[[effect]]
kind = "viscous"
b = 0.0436
"""
PENDULUM_TOML = """name = "pendulum"
input = "volts"
coordinate = "theta"
inertia = 0.01
gain = 1.0

[[effect]]
kind = "gravity"
mgl = 0.2

[[effect]]
kind = "viscous"
b = 0.002

[[effect]]
kind = "coulomb"
fc = 0.003
"""

CLI_CASES = {  # experiment: (model file, options, runs written)
    "step-sweep": (TILT_TOML, ["--levels", "-1.5", "1.5", "10", "--hold", "3", "--kick", "4"], 10),
    "sine": (TILT_TOML, ["--frequencies", "2", "5", "--seconds-each", "2"], 2),
    "free-decay": (PENDULUM_TOML, ["--q0", "1.0", "--seconds", "6"], 1),
}


@pytest.mark.parametrize("experiment", CLI_CASES)
def test_the_cli_writes_runs_that_load_run_reads(
    experiment: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model_text, options, count = CLI_CASES[experiment]
    model = tmp_path / "true.toml"
    model.write_text(model_text, encoding="utf-8")
    out = tmp_path / "runs"
    argv = ["experiment", experiment, "--model", str(model), "--out-dir", str(out), *options]
    assert cellctl_main(argv) == 0
    printed = capsys.readouterr().out
    assert f"wrote {count} runs" in printed and "fit" in printed
    paths = sorted(out.glob("*.csv"))
    assert len(paths) == count
    for path in paths:
        run = load_run(path, "volts", "theta")
        assert run.dt == pytest.approx(1e-3)
        counts = run.q / QUANTUM
        np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
        assert path.read_text(encoding="utf-8").startswith("# ")


def test_the_cli_reports_a_bad_model_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["experiment", "sine", "--model", str(tmp_path / "none.toml"), "--out-dir", "x"]
    assert cellctl_main(argv) == 2
    assert "cannot read the model file" in capsys.readouterr().err


def test_the_juggler_example_names_the_power_law(tmp_path: Path) -> None:
    example = runpy.run_path(str(EXAMPLE))
    summary = example["main"](tmp_path / "data", tmp_path / "img", quick=True)
    assert [n["kind"] for n in summary["named"]] == ["viscous_power"]
    assert close(summary["named"][0]["params"]["delta"], 1.7, rel=0.2)
    assert summary["dropped"] == ["viscous"]
    assert summary["gap_after"] < 0.2 * summary["gap_before"]
    for name in ("juggler-friction-id.png", "juggler-diagnosis.png"):
        assert (tmp_path / "img" / name).stat().st_size > 10_000
    assert len(list((tmp_path / "data").glob("step_*.csv"))) == summary["runs"]


# ---- refusals and fixes found by an exploratory review ---------------------------------------


@pytest.mark.parametrize("dt", [0.002, 0.01, 0.03])
def test_free_decay_fits_at_slower_sample_rates(dt: float) -> None:
    # The end fit's velocity at the release had the wrong sign at 2-30 ms, a spurious reversal
    # that ended the turning points at once ("0 half swings" on a run with 14).
    pendulum = AxisModel(
        "pendulum", "u", "q", 0.01, 1.0, (Gravity(mgl=0.2), Viscous(b=0.002), Coulomb(0.003))
    )
    run = free_decay(SimulatedAxis(pendulum, dt, QUANTUM), 1.0, 10.0)
    fit = fit_free_decay(run, pendulum)
    assert fit.swings >= 10
    assert close(fit.b, 0.002) and close(fit.fc, 0.003)


def test_free_decay_refuses_as_few_swings_as_unknowns() -> None:
    pendulum = AxisModel(
        "pendulum", "u", "q", 0.01, 1.0, (Gravity(mgl=0.2), Viscous(b=0.002), Coulomb(0.003))
    )
    run = free_decay(SimulatedAxis(pendulum, DT, QUANTUM), 0.1, 10.0)  # two half swings
    with pytest.raises(ExperimentError, match=r"2 half swings .* needs at least 4"):
        fit_free_decay(run, pendulum)


@pytest.mark.parametrize("name", ["u,v", " u ", "", 'u"'])
def test_a_column_name_a_csv_header_cannot_hold_is_refused(name: str, tmp_path: Path) -> None:
    axis = AxisModel("tilt", name, "q", INERTIA, GAIN, (Viscous(b=B),))
    with pytest.raises(ExperimentError, match="field 'input'"):
        SimulatedAxis(axis, DT, QUANTUM)
    run = free_decay(SimulatedAxis(tilt(Viscous(b=B)), DT, QUANTUM), 0.0, 0.1)
    with pytest.raises(ExperimentError, match="CSV header"):
        save_runs([run], tmp_path, axis)
    assert not list(tmp_path.iterdir())


def test_step_sweep_refuses_a_velocity_that_never_settles() -> None:
    # No friction: the axis speeds up for as long as a level is held.
    runs = step_sweep(SimulatedAxis(tilt(), DT, QUANTUM), [-1.0, 1.0], hold_s=1.0, kick=3.0)
    with pytest.raises(ExperimentError, match=r"not settled at 2 of 2 levels.*level \+1 "):
        steady_state_curve(runs)


def test_step_sweep_refuses_a_hold_short_against_the_time_constant() -> None:
    # J/b = 0.3 s: a 0.3 s hold after the kick ends far from the steady speed (the fit of
    # these levels was Coulomb −0.168, viscous 0.077 against 0 and 0.0436).
    rig = SimulatedAxis(tilt(Viscous(b=B)), DT, QUANTUM)
    runs = step_sweep(rig, np.linspace(-1, 1, 6), hold_s=0.3, kick=3.0)
    with pytest.raises(ExperimentError, match=r"not settled at 6 of 6 .*--hold"):
        steady_state_curve(runs, tail_s=0.1)
    settled = steady_state_curve(step_sweep(rig, np.linspace(-1, 1, 6), hold_s=2.5, kick=3.0))
    np.testing.assert_allclose(settled.velocities, GAIN * np.linspace(-1, 1, 6) / B, rtol=0.02)


def test_step_sweep_on_a_gravity_loaded_axis_is_refused() -> None:
    # Under gravity the speed varies with q, so no level has a steady state (the linear fit
    # of these levels gave a negative viscous coefficient).
    runs = step_sweep(
        SimulatedAxis(
            tilt(CoulombAsymmetric(FC_POS, FC_NEG), Viscous(b=B), Gravity(mgl=0.1)), DT, QUANTUM
        ),
        np.linspace(-1.7, 1.7, 12),
        hold_s=2.0,
        kick=5.1,
    )
    with pytest.raises(ExperimentError, match="not settled"):
        steady_state_curve(runs)


def test_friction_curve_fits_need_twice_their_unknowns_and_a_rising_torque() -> None:
    v = np.array([-3.0, -2.0, -1.0, 1.0, 2.0, 3.0])
    levels = (0.02 + B * np.abs(v)) * np.sign(v) / GAIN  # an exact line: 3 points a direction
    with pytest.raises(ExperimentError, match=r"3 positive points .* need at least 4"):
        fit_friction_curve(levels, v, GAIN)
    v = np.array([-4.0, -3.0, -2.0, -1.0, 1.0, 2.0, 3.0, 4.0])
    falling = (0.2 - 0.01 * np.abs(v)) * np.sign(v) / GAIN
    with pytest.raises(ExperimentError, match="torque falls as the speed rises"):
        fit_friction_curve(falling, v, GAIN)


def test_sine_fit_takes_the_torque_through_the_actuator_limit() -> None:
    # The juggler's tilt axis with its 10 V amplifier (docs/data/juggler/given.toml): the PD's
    # first commands reach 59 V, which the axis never sees. Fitted to gain·u the inertia was
    # +121 % (+8 % with the command clipped at 10 V: the limit falls with speed).
    truth = tilt(CoulombAsymmetric(FC_POS, FC_NEG), Viscous(b=B), TorqueSaturation(10 * GAIN, 12.8))
    kp, kd = pd_gains(INERTIA, GAIN, 8.0)
    for u_max in (math.inf, 10.0):
        runs = sine_excitation(
            SimulatedAxis(truth, DT, QUANTUM), [0.5, 2.0, 5.0], 1.0, kp=kp, kd=kd, u_max=u_max
        )
        if u_max > 10.0:
            assert max(np.max(np.abs(r.u)) for r in runs) > 50.0
        fit = fit_inertia_friction(runs, truth)
        assert close(fit.inertia, INERTIA, rel=0.02)
        assert close(fit.fc_pos, FC_POS) and close(fit.fc_neg, FC_NEG) and close(fit.b, B)


def test_sine_fit_refuses_runs_where_the_actuator_limit_holds() -> None:
    truth = tilt(CoulombAsymmetric(FC_POS, FC_NEG), Viscous(b=B), TorqueSaturation(0.2, 12.8))
    kp, kd = pd_gains(INERTIA, GAIN, 8.0)
    runs = sine_excitation(
        SimulatedAxis(truth, DT, QUANTUM), [2.0, 5.0], 1.0, seconds_each=4.0, kp=kp, kd=kd
    )
    with pytest.raises(ExperimentError, match=r"at its limit \(torque_saturation\) for 9\d%"):
        fit_inertia_friction(runs, truth)


def test_sine_fit_subtracts_gravity() -> None:
    # Fitted to gain·u, the pendulum's weight went into the inertia (−72 %) and the friction.
    pendulum = AxisModel(
        "pendulum", "u", "q", 0.01, 1.0, (Gravity(mgl=0.2), Viscous(b=0.002), Coulomb(0.003))
    )
    kp, kd = pd_gains(0.01, 1.0, 8.0)
    runs = sine_excitation(
        SimulatedAxis(pendulum, DT, QUANTUM), [0.5, 1.0, 2.0, 5.0], 1.0, kp=kp, kd=kd
    )
    fit = fit_inertia_friction(runs, pendulum)
    assert close(fit.inertia, 0.01, rel=0.02)
    assert close(fit.fc_pos, 0.003, rel=0.15) and close(fit.fc_neg, 0.003, rel=0.15)
    assert close(fit.b, 0.002, rel=0.15)


def test_sine_fit_takes_a_deadzone_and_a_delay_from_the_model() -> None:
    truth = tilt(CoulombAsymmetric(FC_POS, FC_NEG), Viscous(b=B), Deadzone(0.3), Delay(0.004))
    kp, kd = pd_gains(INERTIA, GAIN, 4.0)
    runs = sine_excitation(
        SimulatedAxis(truth, DT, QUANTUM), [0.5, 2.0, 5.0], 1.0, seconds_each=6.0, kp=kp, kd=kd
    )
    fit = fit_inertia_friction(runs, truth)
    assert close(fit.inertia, INERTIA, rel=0.03)
    assert close(fit.fc_pos, FC_POS) and close(fit.fc_neg, FC_NEG) and close(fit.b, B)


def test_sine_excitation_refuses_a_loop_that_stops_tracking() -> None:
    # The default 8 Hz PD with a 10 ms input delay it does not allow for: it oscillated up to
    # ±236 rad, and the fit then blamed "motion both ways".
    truth = tilt(CoulombAsymmetric(FC_POS, FC_NEG), Viscous(b=B), Delay(0.01))
    kp, kd = pd_gains(INERTIA, GAIN, 8.0)
    with pytest.raises(ExperimentError, match="stopped tracking at 1 rad/s"):
        sine_excitation(SimulatedAxis(truth, DT, QUANTUM), [1.0], 1.0, kp=kp, kd=kd)
    with pytest.raises(ExperimentError, match="bandwidth"):
        pd_gains(INERTIA, GAIN, -5.0)
    rig = SimulatedAxis(truth, DT, QUANTUM)
    with pytest.raises(ExperimentError, match="kd"):
        sine_excitation(rig, [1.0], 1.0, kp=kp, kd=-kd)
    with pytest.raises(ExperimentError, match="u_max"):
        sine_excitation(rig, [1.0], 1.0, kp=kp, kd=kd, u_max=math.nan)
