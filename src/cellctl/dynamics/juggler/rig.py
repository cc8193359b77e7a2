"""The whole rig stepped at a fixed dt: the pan and tilt axes (AxisPlant, stick-slip and the
speed-torque line included), the ball held, released or flying, and the catch.

The tilt axis has two models, with the ball (Table 1's inertia and the ball's weight) and without;
the plant in use changes, state carried over, when the ball leaves and when it is caught.

Release timing: the ball leaves when the contact force turns negative (cradle.py) — physics — but
a fabric pouch does not let go at exactly that instant. `release_delay` [s] (drawn per throw by the
campaign, zero-mean) moves the separation: later, the ball rides on while the cradle decelerates;
earlier, it leaves with the cradle's state of that earlier moment (kept for a few steps).
"""

from __future__ import annotations

import itertools
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from cellctl.dynamics.axis import AxisPlant
from cellctl.dynamics.juggler import ball as ballistics
from cellctl.dynamics.juggler.ball import BallState
from cellctl.dynamics.juggler.cradle import CatchDetector, CatchResult, contact_force
from cellctl.dynamics.juggler.geometry import ArmGeometry, CradleState
from cellctl.dynamics.juggler.parameters import RigParameters, pan_model, tilt_model
from cellctl.effects import AxisModel

HISTORY_STEPS = 32  # cradle states kept for an early (negative-delay) release
FLOOR = -0.5  # [m] z of the floor in W (not in the report: the tilt axis 0.5 m up a column)


@dataclass(frozen=True)
class RigModels:
    """The three axis models a rig (true or as its controller believes) is made of."""

    tilt_held: AxisModel
    tilt_thrown: AxisModel
    pan: AxisModel

    @classmethod
    def nominal(cls, p: RigParameters) -> RigModels:
        return cls(tilt_model(p, with_ball=True), tilt_model(p, with_ball=False), pan_model(p))


class Release(NamedTuple):
    t: float  # [s] the moment of separation
    cradle: CradleState  # the cradle then: the ball leaves with its position and velocity


class RigStep(NamedTuple):
    """What happened in one step besides the state."""

    release: Release | None  # the ball left the cradle in this step
    outcome: CatchResult | None  # a flight ended in this step
    reseated: bool = False  # the ball, having only hopped, is back in the cradle


class JugglerRig:
    """The simulated rig. `step(u_pan, u_tilt)` advances dt [s] under amplifier inputs [V]."""

    def __init__(
        self,
        params: RigParameters,
        dt: float,
        *,
        models: RigModels | None = None,
        pan0: float = 0.0,
        tilt0: float = np.pi / 2,
    ) -> None:
        self.params = params
        self.dt = dt
        self.arm = ArmGeometry(params.throw_radius, params.pan_offset)
        m = models or RigModels.nominal(params)
        self._held_plant = AxisPlant(m.tilt_held, dt, q0=tilt0)
        self._thrown_plant = AxisPlant(m.tilt_thrown, dt, q0=tilt0)
        self._tilt = self._held_plant
        self._pan = AxisPlant(m.pan, dt, q0=pan0)
        self.t = 0.0
        self.release_delay = 0.0
        self.held = True
        self.ball = BallState(np.zeros(3), np.zeros(3))
        self._cradle = self._cradle_now()
        self.ball = BallState(self._cradle.p.copy(), self._cradle.v.copy())
        self._history: deque[tuple[float, CradleState]] = deque(maxlen=HISTORY_STEPS)
        self._history.append((self.t, self._cradle))
        self._release_at: float | None = None
        self._last_push = params.g  # [m/s²] the pouch's push per unit mass over the last step
        self._detector: CatchDetector | None = None

    # ---- state ---------------------------------------------------------------------------

    @property
    def pan(self) -> tuple[float, float]:
        """(q [rad], v [rad/s]) of the pan axis."""
        s = self._pan.state
        return s.q, s.v

    @property
    def tilt(self) -> tuple[float, float]:
        """(q [rad], v [rad/s]) of the tilt axis."""
        s = self._tilt.state
        return s.q, s.v

    @property
    def cradle(self) -> CradleState:
        return self._cradle

    @property
    def in_flight(self) -> bool:
        return not self.held

    def _cradle_now(self) -> CradleState:
        (pq, pv), (tq, tv) = self.pan, self.tilt
        return self.arm.cradle(pq, tq, pv, tv)

    def place_ball(self) -> None:
        """Put the ball at rest in the cradle (the operator's hand, §4.5: the 1 s wait)."""
        self._hold()
        self.ball = BallState(self._cradle.p.copy(), self._cradle.v.copy())

    def _hold(self) -> None:
        if not self.held:
            q, v = self.tilt
            self._held_plant.reset(q, v)
            self._tilt = self._held_plant
        self.held = True
        self._release_at = None
        self._last_push = self.params.g
        self._detector = None

    # ---- one step ------------------------------------------------------------------------

    def step(self, u_pan: float, u_tilt: float) -> RigStep:
        g, dt = self.params.g, self.dt
        before = self._cradle
        self._pan.step(u_pan)
        self._tilt.step(u_tilt)
        self.t += dt
        self._cradle = now = self._cradle_now()
        self._history.append((self.t, now))
        release: Release | None = None
        outcome: CatchResult | None = None
        if self.held:
            self.ball = BallState(now.p.copy(), now.v.copy())
            push = contact_force((now.v - before.v) / dt, now.n, g)  # over this step
            if self._release_at is None and push < 0.0:
                # The push is a step's mean: it crossed zero between the middles of the last
                # step and this one, linearly — the release is not rounded to whole steps.
                w = self._last_push / (self._last_push - push) if self._last_push > 0 else 1.0
                crossing = self.t - dt / 2 - (1.0 - w) * dt
                self._release_at = crossing + self.release_delay
            self._last_push = push
            if self._release_at is not None and self._release_at <= self.t:
                release = self._let_go(self._release_at)
        elif self._detector is None:  # missed: the ball falls to the floor and lies there
            if self.ball.p[2] > FLOOR:
                self.ball = ballistics.step(self.ball, dt, g, self.params.ball_drag)
            else:
                self.ball = BallState(np.array([*self.ball.p[:2], FLOOR]), np.zeros(3))
        else:
            self.ball = ballistics.step(self.ball, dt, g, self.params.ball_drag)
            outcome = self._detector.update(self.t, self.ball.p, self.ball.v, now)
            if self._detector.reseated:
                self._hold()
                self.ball = BallState(now.p.copy(), now.v.copy())
                return RigStep(None, None, reseated=True)
            if outcome is not None and outcome.caught:
                self._hold()
                self.ball = BallState(now.p.copy(), now.v.copy())
            elif outcome is not None:
                self._detector = None
        return RigStep(release, outcome)

    def _let_go(self, t_release: float) -> Release:
        """Separate the ball at t_release (≤ now) with the cradle's state then."""
        cradle = self._interpolated(t_release)
        ball = BallState(cradle.p.copy(), cradle.v.copy())
        late = self.t - t_release
        if late > 0.0:
            ball = ballistics.step(ball, late, self.params.g, self.params.ball_drag)
        self.ball = ball
        self.held = False
        self._release_at = None
        self._detector = CatchDetector(self.params.cradle_radius, t_release)
        q, v = self.tilt
        self._thrown_plant.reset(q, v)
        self._tilt = self._thrown_plant
        return Release(t_release, cradle)

    def _interpolated(self, t: float) -> CradleState:
        """The cradle at time t within the kept history (clamped to it)."""
        states = list(self._history)
        if t <= states[0][0]:
            return states[0][1]
        for (t0, c0), (t1, c1) in itertools.pairwise(states):
            if t <= t1:
                w = (t - t0) / (t1 - t0)
                n = c0.n + w * (c1.n - c0.n)
                return CradleState(
                    c0.p + w * (c1.p - c0.p), c0.v + w * (c1.v - c0.v), n / np.linalg.norm(n)
                )
        return states[-1][1]

    def reset_axes(self, pan: float, tilt: float) -> None:
        """Teleport both axes to rest at (pan, tilt) [rad] (a test's or a campaign's start)."""
        self._pan.reset(pan)
        self._tilt.reset(tilt)
        self._cradle = self._cradle_now()
        self._history.clear()
        self._history.append((self.t, self._cradle))

    def set_models(self, models: RigModels) -> None:
        """Swap in other axis models (a new throw's perturbed rig), keeping the axes' state."""
        (pq, pv), (tq, tv) = self.pan, self.tilt
        self._held_plant = AxisPlant(models.tilt_held, self.dt, q0=tq, v0=tv)
        self._thrown_plant = AxisPlant(models.tilt_thrown, self.dt, q0=tq, v0=tv)
        self._tilt = self._held_plant if self.held else self._thrown_plant
        self._pan = AxisPlant(models.pan, self.dt, q0=pq, v0=pv)
