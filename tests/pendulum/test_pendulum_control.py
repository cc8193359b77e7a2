"""The EKF, the controllers' designs and the supervisor, one at a time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellctl.control.pendulum_common import force_for_cart_acceleration, wrap_angle
from cellctl.control.pendulum_loop import AMPS_PER_SETPOINT, LoopOutput
from cellctl.control.pendulum_rig import SimulatedRig
from cellctl.control.pendulum_stabilisers import (
    LqgStabiliser,
    PidStabiliser,
    SmcStabiliser,
    discretize,
    sliding_dynamics_poles,
)
from cellctl.control.pendulum_supervisor import (
    CatchTrigger,
    Mode,
    stabiliser_named,
    swing_up_named,
)
from cellctl.dynamics.cart_pole import CartPoleParams, CartPoleState
from cellctl.errors import ConfigError
from cellctl.estimation.cart_pole_ekf import CartPoleEkf, EkfEstimate, frictionless_accelerations

P = CartPoleParams()


def estimate(x: float, theta: float, xd: float = 0.0, thd: float = 0.0) -> EkfEstimate:
    return EkfEstimate(CartPoleState(x, theta, xd, thd), 0.0, 0.0)


def test_wrap_angle() -> None:
    assert wrap_angle(2 * math.pi + 0.1) == pytest.approx(0.1)
    assert wrap_angle(-2 * math.pi - 0.1) == pytest.approx(-0.1)
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi


def test_the_collocated_map_gives_the_asked_cart_acceleration() -> None:
    for theta, thd, a in ((0.3, 1.0, 2.0), (2.5, -4.0, -1.5), (math.pi, 0.0, 3.0)):
        force = force_for_cart_acceleration(P, theta, thd, a)
        assert frictionless_accelerations(P, theta, thd, force)[0] == pytest.approx(a)


def closed_loop_radius(K: np.ndarray) -> float:
    A, B = discretize(P, 0.005)
    return float(max(abs(np.linalg.eigvals(A - B @ K.reshape(1, 4)))))


def test_lqg_and_pid_stabilise_the_linear_model() -> None:
    assert closed_loop_radius(LqgStabiliser(P).K) < 1.0
    pid = PidStabiliser(P)
    # the PID's effective state feedback: its integral acts as (m·l·ẋ + J·θ̇)/(m·g·l)
    mgl = P.tip_mass * P.gravity * P.tip_distance
    k_eff = np.array(
        [
            pid.k_x,
            pid.k_p,
            pid.k_v + pid.k_i * P.tip_mass * P.tip_distance / mgl,
            pid.k_d + pid.k_i * P.pendulum_inertia / mgl,
        ]
    )
    poles = np.sort(
        np.log(
            np.linalg.eigvals(
                discretize(P, 0.005)[0] - discretize(P, 0.005)[1] @ k_eff.reshape(1, 4)
            )
        ).real
        / 0.005
    )
    np.testing.assert_allclose(poles, np.sort(pid.gains.poles), rtol=1e-6)


def test_the_sliding_surface_has_stable_sliding_dynamics() -> None:
    poles = np.sort_complex(sliding_dynamics_poles(SmcStabiliser(P), P))
    assert sum(abs(p) < 1e-6 for p in poles) == 1  # the s direction itself
    assert all(p.real < -0.1 for p in poles if abs(p) > 1e-6)


def test_the_ekf_tracks_a_quantized_swing_with_the_thesis_weights() -> None:
    rig = SimulatedRig(P, swing_up="pendulum_energy", stabiliser="lqg")
    rig.start_hanging_at_left()
    rig.enable(True)
    errors = []
    for _ in range(600):  # 3 s of swinging up
        s = rig.loop_step()
        z = s.out.estimate.state
        errors.append((abs(z.x_dot - s.truth.x_dot), abs(z.theta_dot - s.truth.theta_dot)))
    vel, rate = np.median(np.array(errors[100:]), axis=0)
    assert vel < 0.05 and rate < 0.3  # [m/s], [rad/s]: the median over the swing
    with pytest.raises(ConfigError, match="Q needs 4"):
        CartPoleEkf(P, q_diag=(1.0, 1.0))


def test_catch_trigger_on_angle_and_energy() -> None:
    trigger = CatchTrigger()
    assert trigger.catches(P, estimate(0.0, 2 * math.pi + 0.1))
    assert not trigger.catches(P, estimate(0.0, 0.5))  # too far from upright
    assert not trigger.catches(P, estimate(0.0, 0.1, thd=6.0))  # too much energy


def test_controllers_by_name() -> None:
    assert swing_up_named("sign_based", P).name == "sign_based"
    assert stabiliser_named("smc", P).name == "smc"
    with pytest.raises(ConfigError, match="choose from full_energy"):
        swing_up_named("bang", P)
    with pytest.raises(ConfigError, match="choose from pid, lqg, smc"):
        stabiliser_named("mpc", P)


def test_one_controller_at_a_time_and_off_means_no_current() -> None:
    rig = SimulatedRig(P)
    rig.start_hanging_at_left()
    s = rig.loop_step()
    assert s.out.mode is Mode.OFF and s.out.setpoint == 0
    rig.enable(True)
    modes = {rig.loop_step().out.mode for _ in range(1400)}
    assert modes == {Mode.SWING_UP, Mode.STABILISE}
    rig.enable(False)
    assert rig.loop_step().out.current == 0.0


class PushRight:
    """A loop that commands +10 A whatever it reads: the cart driven into the right stop."""

    def step(self, x_meas: float, theta_meas: float) -> LoopOutput:
        state = CartPoleState(x_meas, theta_meas, 0.0, 0.0)
        return LoopOutput(EkfEstimate(state, 0.0, 0.0), 1767, 1767 * AMPS_PER_SETPOINT,
                          Mode.STABILISE, 0.0, 0.0)  # fmt: skip


def test_an_impact_is_a_contact_even_while_the_cart_is_pushed_on_into_the_stop() -> None:
    rig = SimulatedRig(P)
    rig.plant.reset(CartPoleState(P.half_rail - 0.01, math.pi, 0.0, 0.0))
    rig.loop = PushRight()  # type: ignore[assignment]
    samples = [rig.loop_step() for _ in range(40)]
    assert samples[-1].truth.x == P.half_rail  # against the stop, pushed on
    hits = [i for i, s in enumerate(samples) if s.contact]
    assert len(hits) == 1 and samples[hits[0] - 1].truth.x_dot > 0.1  # it arrived, once
