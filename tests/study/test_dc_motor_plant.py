"""The DC-motor bench's plant: the batch integrator against AxisPlant, stick-slip, the amplifier's
bandwidth, the encoder."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellctl.dynamics import AxisPlant
from cellctl.dynamics.dc_motor import (
    BatchAxisPlant,
    BenchAxis,
    Encoder,
    ServoAmplifier,
    dc_motor_model,
)
from cellctl.effects import AxisModel, Coulomb, CoulombPosition, Delay, Viscous
from cellctl.errors import ConfigError

DT = 1e-3  # [s]
IDEAL = ServoAmplifier(bandwidth_hz=1.0, order=0, torque_limit=10.0)


def _torques(seed: int, n: int) -> np.ndarray:
    """A command that sticks, breaks away, reverses and rests: steps and a sine, ±2.4 N·m."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    levels = rng.uniform(-2.4, 2.4, size=n // 50 + 1).repeat(50)[:n]
    return levels * (0.5 + 0.5 * np.sin(2 * math.pi * 3.0 * t))


@pytest.mark.parametrize(
    "model",
    [
        dc_motor_model(),
        AxisModel("coulomb", "u", "q", 0.002, 1.0, (Coulomb(fc=0.5, fs=0.9), Viscous(b=0.05))),
        AxisModel("by position", "u", "q", 0.002, 1.0, (CoulombPosition(0.6, 0.2, 0.5, 0.1),)),
    ],
    ids=["paper", "coulomb", "coulomb_position"],
)
def test_the_batch_plant_steps_exactly_as_axis_plant(model: AxisModel) -> None:
    substeps, n = 10, 400
    batch = BatchAxisPlant(model, IDEAL, batch=3, dt=DT, substeps=substeps)
    refs = [AxisPlant(model, DT / substeps) for _ in range(3)]
    u = np.stack([_torques(seed, n) for seed in range(3)], axis=1)  # (n, 3)
    q_batch, q_ref = np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        batch.step(u[k])
        q_batch[k] = batch.q
        for j, plant in enumerate(refs):
            for _ in range(substeps):
                state = plant.step(float(u[k, j]))
            q_ref[k, j] = state.q
    assert np.ptp(q_ref) > 0.5  # it moved
    np.testing.assert_allclose(q_batch, q_ref, rtol=0, atol=1e-12)


def test_the_batch_plant_with_the_amplifier_matches_the_bench_axis() -> None:
    model, amp = dc_motor_model(), ServoAmplifier(120.0, 2, 3.0)
    enc = Encoder(2**20)
    ref = BenchAxis(model, amp, enc, dt=DT, substeps=10)
    ref.reset(0.0)
    batch = BatchAxisPlant(model, amp, batch=1, dt=DT, substeps=10)
    u = np.clip(_torques(7, 500), -3.0, 3.0)
    for k in range(len(u)):
        reading = ref.step(float(u[k]))
        batch.step(u[k : k + 1])
        assert enc.read(batch.q)[0] == pytest.approx(reading, abs=1e-12)


def test_a_push_below_the_breakaway_never_moves_the_motor_and_one_above_does() -> None:
    plant = BatchAxisPlant(dc_motor_model(), IDEAL, batch=4, dt=DT)
    push = np.array([1.0, -1.49, 1.51, -2.0])  # [N·m]; the breakaway is 1.5
    for _ in range(200):
        plant.step(push)
    assert plant.q[0] == 0.0 and plant.q[1] == 0.0
    assert plant.stuck[:2].all()
    assert plant.q[2] > 0.05 and plant.q[3] < -0.05
    assert not plant.stuck[2:].any()


def test_sliding_follows_the_papers_friction_curve_and_sticks_again_when_released() -> None:
    # After a kick, 1.0 N·m holds the motor where fc + b·v = 1.0 (the Stribeck part has died
    # out): v = (1.0 − 0.8) / 0.01 = 20 rad/s; the time constant J/b is 0.11 s.
    plant = BatchAxisPlant(dc_motor_model(), IDEAL, batch=1, dt=DT, substeps=4)
    for _ in range(20):
        plant.step([2.0])
    for _ in range(1000):
        plant.step([1.0])
    stribeck_left = 0.7 * math.exp(-20.0 / 2.0)  # [N·m]
    assert plant.v[0] == pytest.approx((0.2 - stribeck_left) / 0.01, rel=2e-3)
    for _ in range(100):
        plant.step([0.0])
    assert plant.v[0] == 0.0 and plant.stuck[0]


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("f", [12.0, 120.0, 600.0])
def test_the_amplifier_passes_a_sine_with_its_designed_gain(order: int, f: float) -> None:
    # A free, frictionless inertia would integrate; read the amplifier output itself.
    amp = ServoAmplifier(bandwidth_hz=120.0, order=order, torque_limit=10.0)
    free = AxisModel("free", "u", "q", 1.0, 1.0, ())
    dt = 1.0 / (100.0 * f)  # a hundred samples a period (the discretization is exact)
    plant = BatchAxisPlant(free, amp, batch=1, dt=dt, substeps=1)
    n = max(1000, round(0.06 / dt))  # ten periods, and 60 ms for the transient to die out
    t = np.arange(n) * dt
    out = np.empty(n)
    for k in range(n):
        plant.step([math.sin(2 * math.pi * f * t[k])])
        out[k] = plant.tau[0]
    settled = out[n // 2 :]
    gain = (settled.max() - settled.min()) / 2.0
    expected = float(amp.response(f))
    assert gain == pytest.approx(expected, rel=0.02)
    if f == 120.0:
        assert expected == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-12)  # 3 dB down


def test_the_encoder_floors_to_its_counts() -> None:
    enc = Encoder(4096)
    r = 2 * math.pi / 4096
    np.testing.assert_array_equal(enc.read([0.0, 0.4 * r, r, -0.1 * r]), [0.0, 0.0, r, -r])


def test_bad_plant_settings_are_refused_with_the_valid_choices() -> None:
    with pytest.raises(ConfigError, match=r"order must be one of \(0, 1, 2\)"):
        ServoAmplifier(order=3)
    with pytest.raises(ConfigError, match="counts_per_rev"):
        Encoder(0)
    delayed = dc_motor_model().with_effects([*dc_motor_model().effects, Delay(seconds=0.002)])
    with pytest.raises(ConfigError, match="input delay"):
        BatchAxisPlant(delayed, IDEAL, batch=1, dt=DT)
