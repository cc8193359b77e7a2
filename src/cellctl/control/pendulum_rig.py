"""The simulated rig as the firmware sees it: the plant at 1 ms, the encoders, and the 5 ms
loop. `loop_step()` is one period of the Arduino: read the counters, run the loop, hold the
amplifier's current for the period while the plant integrates.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from cellctl.control.pendulum_common import wrap_angle
from cellctl.control.pendulum_loop import LOOP_PERIOD, LoopOutput, PendulumLoop
from cellctl.control.pendulum_supervisor import (
    CatchTrigger,
    FrictionFeedforward,
    Mode,
    Supervisor,
    stabiliser_named,
    swing_up_named,
)
from cellctl.dynamics.cart_pole import CartPoleParams, CartPolePlant, CartPoleState
from cellctl.dynamics.cart_pole_disturbance import CartPoleDisturbance, DisturbanceProcess
from cellctl.dynamics.cart_pole_encoders import Encoders, EncoderSpec
from cellctl.estimation.cart_pole_ekf import CartPoleEkf

PLANT_STEPS_PER_LOOP = 5  # the plant's 1 ms inside the loop's 5 ms
IMPACT_SPEED = 1e-3  # [m/s] an impact slower than this is a cart resting on the stop, not a hit


class RigSample(NamedTuple):
    """One loop period: the truth after it and what the firmware saw and did."""

    t: float  # [s] sim time at the end of the period
    truth: CartPoleState
    x_meas: float  # [m] the encoder reading the loop used (start of the period)
    theta_meas: float  # [rad]
    out: LoopOutput
    contact: bool  # the cart hit an end stop during the period


class SimulatedRig:
    """A rig with its firmware: `truth` parameters for the plant, `nominal` ones for the
    controllers and the EKF (they differ in the robustness runs)."""

    def __init__(
        self,
        truth: CartPoleParams,
        nominal: CartPoleParams | None = None,
        *,
        swing_up: str = "pendulum_energy",
        stabiliser: str = "lqg",
        encoders: EncoderSpec | None = None,
        trigger: CatchTrigger | None = None,
        feedforward: FrictionFeedforward | None = None,
        disturbance: CartPoleDisturbance | None = None,
        disturbance_stream: int = 0,
    ) -> None:
        self.truth = truth
        self.nominal = nominal or truth
        self.plant = CartPolePlant(truth, dt=LOOP_PERIOD / PLANT_STEPS_PER_LOOP)
        self.disturbance = (
            DisturbanceProcess(disturbance, self.plant.dt, stream=disturbance_stream)
            if disturbance is not None and disturbance.active
            else None
        )  # on the plant only: the controllers and the EKF know nothing of it
        self.encoders = Encoders(encoders or EncoderSpec(), truth)
        ff = feedforward or FrictionFeedforward(half_rail=self.nominal.half_rail)
        self.supervisor = Supervisor(
            self.nominal,
            swing_up_named(swing_up, self.nominal),
            stabiliser_named(stabiliser, self.nominal),
            trigger=trigger,
            feedforward=ff,
        )
        self.loop = PendulumLoop(self.nominal, self.supervisor, CartPoleEkf(self.nominal))
        self.time = 0.0
        self.last: RigSample | None = None

    def start_hanging_at_left(self) -> None:
        """The thesis's start (section 10.1): the cart against the left end stop, the pendulum
        hanging at rest, then `r`."""
        state = CartPoleState(-self.truth.half_rail, math.pi, 0.0, 0.0)
        self.plant.reset(state)
        self.reset_encoders()
        self.time = 0.0

    def reset_encoders(self) -> None:
        """The `r` command."""
        self.encoders.reset(self.plant.state)
        x, theta = self.encoders.read(self.plant.state)
        self.loop.reset(x, theta)

    def select(self, *, swing_up: str | None = None, stabiliser: str | None = None) -> None:
        """`swup=x`, `stab=x`."""
        self.supervisor.set_controllers(
            None if swing_up is None else swing_up_named(swing_up, self.nominal),
            None if stabiliser is None else stabiliser_named(stabiliser, self.nominal),
        )

    def enable(self, on: bool) -> None:
        """`1` / `0`."""
        self.supervisor.enable(on)

    def loop_step(self) -> RigSample:
        x_meas, theta_meas = self.encoders.read(self.plant.state)
        out = self.loop.step(x_meas, theta_meas)
        hits = 0
        for _ in range(PLANT_STEPS_PER_LOOP):
            before, contacts = self.plant.state.x_dot, self.plant.contacts
            if self.disturbance is None:
                self.plant.step(out.current)
            else:
                force, torque = self.disturbance.step()
                self.plant.step(out.current, cart_force=force, pendulum_torque=torque)
            # a cart pushed while resting on the stop is not hitting it; one arriving is
            if self.plant.contacts > contacts and abs(before) >= IMPACT_SPEED:
                hits += 1
        self.time += LOOP_PERIOD
        sample = RigSample(self.time, self.plant.state, x_meas, theta_meas, out, hits > 0)
        self.last = sample
        return sample

    @property
    def mode(self) -> Mode:
        return self.supervisor.mode

    def angle_error(self) -> float:
        """|θ_w| of the truth [rad]."""
        return abs(wrap_angle(self.plant.state.theta))
