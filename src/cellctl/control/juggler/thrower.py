"""The juggler's controller for one throw, and one throw run on a rig.

The controller steps the plan's references through the two servos (servo.py), with the model it
believes in (the nominal RigModels: the ball held until the planned release, thrown after). Just
after the planned release it estimates where the ball will come down from its own encoders
(catch.py) and moves the rest of the pan and tilt references onto that catch pose (retarget.py).
It never sees the true rig's friction, inertia or release moment.

With the ball tracker (`ControllerSettings.ball_sensor`, sensors/ball_tracker.py) the encoders'
estimate becomes the prior of a ballistic fit (ball_fit.py); every tracker sample that arrives
after it refines the fit, and while the ball is more than `reaim_until` [s] from its predicted
arrival the pan and tilt references are moved again onto the new catch pose (when it moved by
more than `reaim_threshold`). No sample: the encoders' estimate stands.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from cellctl.control.juggler.ball_fit import BallFit
from cellctl.control.juggler.catch import (
    CatchEstimate,
    estimate_catch,
    estimate_from_ball,
    release_state,
)
from cellctl.control.juggler.lead import Lead
from cellctl.control.juggler.servo import AxisServo, ServoGains
from cellctl.dynamics.juggler.encoder import Encoder
from cellctl.dynamics.juggler.geometry import ArmGeometry
from cellctl.dynamics.juggler.parameters import RigParameters
from cellctl.dynamics.juggler.rig import JugglerRig, Release, RigModels
from cellctl.geometry import Array
from cellctl.planning.juggler.piecewise import PlanLimits
from cellctl.planning.juggler.plan import Reference, ThrowPlan
from cellctl.planning.juggler.release import ball_at_release
from cellctl.planning.juggler.retarget import retarget
from cellctl.sensors.ball_tracker import BallSample, BallTracker

CORRECTION_DELAY = 0.005  # [s] after the planned release: the fit's window is complete by then
GIVE_UP_AFTER = 1.5  # [s] past the plan's end without an outcome: the ball is lost


def default_tilt_gains() -> ServoGains:
    """A lead retuned for 1 ms sampling (lead.py: 56° phase margin, 35 dB gain margin, crossover
    31 rad/s; the report's C(z) is unstable on the sampled plant, and a stiffer lead turns one
    encoder count into a jolt that throws the ball at the wrong moment), the
    report's 0.6 V friction cancellation outside one encoder count, the model feedforward."""
    return ServoGains(
        lead=Lead(gain=4.0, zero=0.1, pole=0.011),
        cancel_volts=0.6,
        deadband=2.0 * np.pi / 4096,
    )


def default_pan_gains() -> ServoGains:
    """The report's pan loop, Kp = 50 V/rad (§5.2, Fig. 35), with feedforward; its cancellation
    suggestion (the pan's Coulomb level, 0.175 N·m / 0.34 N·m/V ≈ 0.5 V)."""
    return ServoGains(kp_volts=50.0, cancel_volts=0.5, deadband=2.0 * np.pi / 4096)


@dataclass(frozen=True, kw_only=True)
class ControllerSettings:
    tilt: ServoGains = field(default_factory=default_tilt_gains)
    pan: ServoGains = field(default_factory=default_pan_gains)
    limits: PlanLimits = field(default_factory=PlanLimits)
    catch_correction: bool = True  # re-aim the catch from the measured release
    release_lag: float = 1e-3  # [s] the ball leaves this long after the planned release
    # the ball tracker (sensors/ball_tracker.py) and the fit of its samples (ball_fit.py)
    ball_sensor: bool = True  # refine the catch from the tracker; False: the encoders only
    ball_noise_sd: float = 0.003  # [m] the tracker's noise per axis, as the fit weighs it
    prior_position_sd: float = 0.005  # [m] the encoders' estimate of the ball at the release
    prior_speed_sd: float = 0.03  # [m/s] per axis (their measured spread: docs/juggler.md)
    sensor_skip: float = 0.003  # [s] samples this soon after the planned release are ignored
    reaim_until: float = 0.15  # [s] no re-aim closer than this to the predicted arrival
    reaim_threshold: float = 5e-4  # [rad] a new catch pose this close to the last is not used


class ThrowController:
    """Runs one plan at a time on readings of both encoders."""

    def __init__(
        self, params: RigParameters, settings: ControllerSettings, dt: float, models: RigModels
    ) -> None:
        self.params = params
        self.settings = settings
        self.dt = dt
        self.models = models
        self.arm = ArmGeometry(params.throw_radius, params.pan_offset)
        self._tilt_servo = AxisServo(settings.tilt, dt, params.voltage_limit)
        self._pan_servo = AxisServo(settings.pan, dt, params.voltage_limit)
        self.plan: ThrowPlan | None = None
        self.tilt_ref: Reference | None = None
        self.pan_ref: Reference | None = None
        self.estimate: CatchEstimate | None = None
        self._release_index = 0
        self._tilt_readings: list[float] = []
        self.fit: BallFit | None = None
        self.reaims = 0  # catch poses moved from the tracker's samples in this throw
        self._reaim_closed = True

    def start(self, plan: ThrowPlan) -> None:
        """Begin a throw: sample 0 of `plan` comes next."""
        self.plan = plan
        self.tilt_ref, self.pan_ref = plan.tilt, plan.pan
        self._release_index = plan.release_index
        self.estimate = None
        self._tilt_readings = []
        self.fit = None
        self.reaims = 0
        self._reaim_closed = False

    def start_motion(self, tilt: Reference, pan: Reference, *, holding_ball: bool) -> None:
        """Begin a plain move (back to the start pose, or to rest): no release, no catch."""
        self.tilt_ref, self.pan_ref = tilt, pan
        self._release_index = len(tilt.q) + 1 if holding_ball else 0
        self.estimate = None
        self._tilt_readings = []
        self.fit = None
        self._reaim_closed = True

    @property
    def predicted_landing(self) -> Array:
        """(3,) [m] where the controller expects the ball: its estimate, else the plan's."""
        if self.estimate is not None:
            return self.estimate.landing
        assert self.plan is not None
        return self.plan.goal.landing

    def update(
        self,
        k: int,
        pan_measured: float,
        tilt_measured: float,
        ball_samples: Sequence[BallSample] = (),
    ) -> tuple[float, float]:
        """(u_pan, u_tilt) [V] for sample k of the plan (held at its end beyond it);
        `ball_samples`: the tracker's samples delivered since the last call, stamped [s] from
        the throw's start (sample k is at k·dt)."""
        plan, tref, pref = self.plan, self.tilt_ref, self.pan_ref
        assert tref is not None and pref is not None
        self._tilt_readings.append(tilt_measured)
        if (
            self.settings.catch_correction
            and plan is not None
            and self._release_index == plan.release_index
            and self.estimate is None
            and k == plan.release_index + round(CORRECTION_DELAY / self.dt)
        ):
            self._correct(k)
        if ball_samples and self.fit is not None and not self._reaim_closed:
            self._refine(k, ball_samples)
        tref, pref = self.tilt_ref, self.pan_ref
        assert tref is not None and pref is not None
        i = min(k, len(tref.q) - 1)
        j = min(k, len(pref.q) - 1)
        at_rest = k >= len(tref.q)
        tilt_model = self.models.tilt_held if k < self._release_index else self.models.tilt_thrown
        u_tilt = self._tilt_servo.update(
            tilt_model,
            tref.q[i],
            0.0 if at_rest else tref.v[i],
            0.0 if at_rest else tref.a[i],
            tilt_measured,
        ).u
        pan_rest = k >= len(pref.q)
        u_pan = self._pan_servo.update(
            self.models.pan,
            pref.q[j],
            0.0 if pan_rest else pref.v[j],
            0.0 if pan_rest else pref.a[j],
            pan_measured,
        ).u
        return u_pan, u_tilt

    def _correct(self, k: int) -> None:
        plan, tref, pref = self.plan, self.tilt_ref, self.pan_ref
        assert plan is not None and tref is not None and pref is not None
        readings = np.asarray(self._tilt_readings)
        tilt, speed = release_state(
            readings, tref.q, tref.v, plan.release_index, self.dt, lag=self.settings.release_lag
        )
        p, s = self.params, self.settings
        pan0 = float(pref.q[0])
        if s.ball_sensor:  # the fit's prior: the ball as the encoders see it leave
            t0 = plan.release_index * self.dt + s.release_lag
            self.fit = BallFit(
                ball_at_release(self.arm, tilt, speed, pan0),
                t0,
                g=p.g,
                noise_sd=s.ball_noise_sd,
                prior_position_sd=s.prior_position_sd,
                prior_speed_sd=s.prior_speed_sd,
            )
            self._reaim_closed = False
        estimate = estimate_catch(self.arm, tilt, speed, p.g, p.ball_drag, pan=pan0)
        if estimate is None:
            return
        self._aim(k, estimate)

    def _refine(self, k: int, samples: Sequence[BallSample]) -> None:
        """Add the tracker's new samples to the fit and re-aim from it."""
        fit, plan, s = self.fit, self.plan, self.settings
        assert fit is not None and plan is not None
        added = 0
        for sample in samples:
            if sample.stamp >= plan.release_time + s.sensor_skip:
                fit.add(sample.stamp, sample.p)
                added += 1
        if not added:
            return
        now = k * self.dt
        p = self.params
        previous = self.estimate
        release = (
            (previous.release_tilt, previous.release_speed) if previous else (math.nan, math.nan)
        )
        estimate = estimate_from_ball(
            self.arm, fit.state(now), now - fit.t0, p.g, p.ball_drag, release=release
        )
        if estimate is None:
            return
        if estimate.arrival_time < s.reaim_until:
            self._reaim_closed = True  # too late to move the cradle calmly: keep the last aim
            return
        if previous is not None and (
            abs(estimate.pan - previous.pan) < s.reaim_threshold
            and abs(estimate.tilt - previous.tilt) < s.reaim_threshold
        ):
            return
        self.reaims += 1
        self._aim(k, estimate)

    def _aim(self, k: int, estimate: CatchEstimate) -> None:
        """Move the rest of both references onto the catch pose of `estimate`."""
        tref, pref = self.tilt_ref, self.pan_ref
        assert tref is not None and pref is not None
        self.estimate = estimate
        lim = self.settings.limits
        self.tilt_ref = retarget(
            tref,
            k,
            estimate.tilt,
            dt=self.dt,
            v_max=50.0,
            a_max=lim.release_deceleration,
            j_max=lim.tilt_jerk,
        )
        self.pan_ref = retarget(
            pref,
            k,
            estimate.pan,
            dt=self.dt,
            v_max=lim.pan_speed,
            a_max=lim.pan_acceleration,
            j_max=lim.pan_jerk,
        )


class ThrowResult(NamedTuple):
    """What one throw did, measured on the simulated rig (the truth, not the controller's view)."""

    caught: bool
    distance: float  # [m] the ball's centre from the hoop's centre where it crossed the hoop
    released: bool
    release_time: float  # [s] from the throw's start (nan if never released)
    release_tilt: float  # [rad] the true arm angle at the separation
    release_speed: float  # [rad/s] the true arm speed at the separation
    landing: Array  # (3,) [m] where the ball crossed the hoop's plane (nan if never)
    predicted_landing: Array  # (3,) [m] the controller's expectation
    catch_pan: float  # [rad] the pose it aimed the cradle at
    catch_tilt: float  # [rad]
    duration: float  # [s] simulated
    aimed_by: str = "plan"  # what the last catch pose came from: plan, encoders or tracker
    reaims: int = 0  # catch poses moved from the tracker's samples


class ThrowRun:
    """One throw on a rig, a step at a time: place the ball, run the plan, end at the outcome."""

    def __init__(
        self,
        rig: JugglerRig,
        controller: ThrowController,
        plan: ThrowPlan,
        pan_encoder: Encoder,
        tilt_encoder: Encoder,
        *,
        tracker: BallTracker | None = None,
    ) -> None:
        self.rig, self.controller, self.plan = rig, controller, plan
        self._encoders = (pan_encoder, tilt_encoder)
        self._tracker = tracker
        rig.place_ball()
        controller.start(plan)
        self.t0 = rig.t
        self.k = 0
        self._last = plan.n + int(GIVE_UP_AFTER / plan.dt)
        self._release: Release | None = None
        self._release_tilt = self._release_speed = float("nan")
        self.result: ThrowResult | None = None

    def step(self) -> ThrowResult | None:
        """Advance one dt; the result once the throw is over (then every later call)."""
        if self.result is not None:
            return self.result
        rig, (pan_encoder, tilt_encoder) = self.rig, self._encoders
        samples: list[BallSample] = []
        if self._tracker is not None:  # the camera's frames, restamped on the throw's clock
            self._tracker.observe(rig.t, rig.ball.p)
            samples = [
                BallSample(s.stamp - self.t0, s.available - self.t0, s.p)
                for s in self._tracker.ready(rig.t)
            ]
        u_pan, u_tilt = self.controller.update(
            self.k, pan_encoder.read(rig.pan[0]), tilt_encoder.read(rig.tilt[0]), samples
        )
        step = rig.step(u_pan, u_tilt)
        self.k += 1
        if step.reseated:
            self._release = None
        if step.release is not None:
            self._release = step.release
            c = step.release.cradle  # the arm's state at the separation, from the cradle's
            self._release_tilt = float(np.arccos(np.clip(-c.p[2] / rig.arm.radius, -1.0, 1.0)))
            self._release_speed = float(np.linalg.norm(c.v)) / rig.arm.radius
        if step.outcome is not None:
            o = step.outcome
            self.result = self._finish(o.caught, o.distance, o.point)
        elif self.k >= self._last:
            self.result = self._finish(False, float("inf"), np.full(3, np.nan))
        return self.result

    def _finish(self, caught: bool, distance: float, point: Array) -> ThrowResult:
        c, release = self.controller, self._release
        plan = c.plan
        assert plan is not None
        est = c.estimate
        return ThrowResult(
            caught,
            distance,
            release is not None,
            release.t - self.t0 if release is not None else float("nan"),
            self._release_tilt,
            self._release_speed,
            point,
            c.predicted_landing,
            est.pan if est is not None else plan.goal.catch_pan,
            est.tilt if est is not None else plan.goal.catch_tilt,
            self.rig.t - self.t0,
            est.source if est is not None else "plan",
            c.reaims,
        )


def run_throw(
    rig: JugglerRig,
    controller: ThrowController,
    plan: ThrowPlan,
    pan_encoder: Encoder,
    tilt_encoder: Encoder,
    *,
    tracker: BallTracker | None = None,
) -> ThrowResult:
    """Place the ball, run `plan` on the rig until the ball is caught or lost."""
    run = ThrowRun(rig, controller, plan, pan_encoder, tilt_encoder, tracker=tracker)
    while (result := run.step()) is None:
        pass
    return result
