"""Jerk-limited online setpoints through ruckig: a new target may arrive every tick.

Two regimes, chosen by what the caller gives:

- A target position alone (a point to go to): ruckig's position interface plans a time-optimal,
  jerk-limited move onto it, all joints arriving together, re-planned whenever the target
  changes — so a target that jumps never makes the reference jump.
- A smooth moving target, given with its velocity and acceleration (the acceleration changing
  within the jerk limit from tick to tick): it is previewed `horizon` ahead (constant
  acceleration) and ruckig asked to arrive there no sooner than then. Planning onto the target
  itself every tick makes ruckig trail it, by up to 5° (measured); the preview follows the seed
  ellipse to 0.002 mm.
- A stepping target — one whose acceleration jumps, as a target computed from 120 Hz sensor
  samples does at each new sample: the preview would amplify the steps (1 µrad steps became
  15 mrad excursions, measured), so ruckig's velocity interface is steered instead onto the
  target's velocity plus a correction, v = v_target + kp·(q_target − q), within the limits; it
  passes 1e-5 rad steps as 2e-5 rad (measured, kp = 20 /s, 1 kHz). The command aims at the tick
  before: ruckig's output is one tick ahead of its input state.
"""

from __future__ import annotations

from enum import Enum
from typing import NamedTuple, overload

import numpy as np
import ruckig
from ruckig import RuckigError

from cellctl.errors import CellctlError
from cellctl.geometry import Array


class SetpointError(CellctlError):
    """The stream cannot follow its target: a target that is not finite, or one ruckig refuses
    (past a limit it validates)."""


VELOCITY_CUTOFF_HZ = 20.0  # [Hz] low-pass on a stepping target's velocity (kp undoes its lag)
STEPPING_HOLD = 200  # ticks a stepping target keeps the velocity mode after its last step
PREVIEW_STRETCH = 3.0  # a preview planned longer than this × its horizon is given up


class StreamResult(Enum):
    WORKING = "working"  # still on the way to the target
    FINISHED = "finished"  # the setpoint has reached the target state


class Setpoint(NamedTuple):
    q: Array  # (n,) [rad]
    v: Array  # (n,) [rad/s]
    a: Array  # (n,) [rad/s²]
    result: StreamResult
    limited: bool = False  # the target's velocity or acceleration was beyond a limit and held


class SetpointStream:
    """One ruckig instance, stepped at the servo period."""

    def __init__(
        self,
        q0: Array,
        *,
        dt: float,
        max_velocity: Array,
        max_acceleration: Array,
        max_jerk: Array,
        horizon: float = 0.01,  # [s] preview of a smooth moving target
        kp: float = 20.0,  # [1/s] position correction while following a stepping target
    ) -> None:
        n = len(q0)
        self.dt = float(dt)
        self._otg = ruckig.Ruckig(n, self.dt)
        self._inp = ruckig.InputParameter(n)
        self._out = ruckig.OutputParameter(n)
        self._inp.current_position = list(map(float, q0))
        self._inp.current_velocity = [0.0] * n
        self._inp.current_acceleration = [0.0] * n
        self._inp.target_position = list(map(float, q0))
        self._inp.target_velocity = [0.0] * n
        self._inp.max_velocity = list(map(float, max_velocity))
        self._inp.max_acceleration = list(map(float, max_acceleration))
        self._inp.max_jerk = list(map(float, max_jerk))
        # All joints of a move arrive together: a straight-ish joint path on a far jump.
        self._inp.synchronization = ruckig.Synchronization.Time
        self.kp = float(kp)
        self.horizon = float(horizon)
        self._stepping = 0  # ticks left in the velocity mode
        self._v_smooth: Array | None = None
        self._v_alpha = self.dt / (self.dt + 1.0 / (2.0 * np.pi * VELOCITY_CUTOFF_HZ))
        self._previous: tuple[Array, Array, Array] | None = None  # the last moving target
        self._zero = [0.0] * n
        self._v_max = np.array(self._inp.max_velocity)
        self._a_max = np.array(self._inp.max_acceleration)
        self._j_max = np.array(self._inp.max_jerk)

    def _smooth(self, at: Array) -> bool:
        """Whether the target has been smooth — its acceleration moving within the jerk limit —
        for the last STEPPING_HOLD ticks. Switching back and forth would disturb the preview
        with every sensor sample, so a stepping target keeps the velocity mode a while."""
        if self._previous is not None and np.any(
            np.abs(at - self._previous[2]) > self._j_max * self.dt
        ):
            self._stepping = STEPPING_HOLD
        elif self._stepping > 0:
            self._stepping -= 1
        return self._stepping == 0

    def stop(self) -> Setpoint:
        """Step one dt of a controlled stop: ruckig's velocity interface onto zero velocity and
        acceleration, as fast as the acceleration and jerk limits allow; once at rest it stays
        (FINISHED). Any later `update` resumes from wherever the stop left the setpoint."""
        inp = self._inp
        inp.minimum_duration = None
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.target_velocity, inp.target_acceleration = self._zero, self._zero
        self._previous, self._v_smooth, self._stepping = None, None, 0
        return self._step(limited=False)

    def update(
        self, target_q: Array, target_v: Array | None = None, target_a: Array | None = None
    ) -> Setpoint:
        """Step one dt towards the target state: (n,) [rad], [rad/s], [rad/s²].

        A moving target should come with its velocity and acceleration, so that the stream can
        follow it rather than plan to stop on it.
        """
        n = len(self._zero)
        qt = np.asarray(target_q, dtype=float).reshape(n)
        vt = np.zeros(n) if target_v is None else np.asarray(target_v, dtype=float).reshape(n)
        at = np.zeros(n) if target_a is None else np.asarray(target_a, dtype=float).reshape(n)
        if not (np.all(np.isfinite(qt)) and np.all(np.isfinite(vt)) and np.all(np.isfinite(at))):
            raise SetpointError(f"setpoint target is not finite: q {qt}, v {vt}, a {at}")
        # Target derivatives are previews (a sensor-driven target is noisy): held to the limits,
        # and the setpoint says so.
        limited = bool(np.any(np.abs(vt) > self._v_max) or np.any(np.abs(at) > self._a_max))
        if limited:
            vt = np.clip(vt, -self._v_max, self._v_max)
            at = np.clip(at, -self._a_max, self._a_max)
        inp = self._inp
        inp.minimum_duration = None
        if target_v is None and target_a is None:
            inp.control_interface = ruckig.ControlInterface.Position
            inp.target_position, inp.target_velocity = qt.tolist(), self._zero
            inp.target_acceleration = self._zero
            self._previous, self._v_smooth = None, None
        elif self.horizon > 0.0 and self._smooth(at):
            # A smooth target (its acceleration changes within the jerk limit): preview it
            # `horizon` ahead and arrive there then, all joints together.
            h = self.horizon
            inp.control_interface = ruckig.ControlInterface.Position
            inp.target_position = (qt + vt * h + at * (h * h / 2)).tolist()
            inp.target_velocity = np.clip(
                vt + at * h, -0.999 * self._v_max, 0.999 * self._v_max
            ).tolist()
            inp.target_acceleration = np.clip(
                at, -0.999 * self._a_max, 0.999 * self._a_max
            ).tolist()
            inp.minimum_duration = h + self.dt
            self._previous = (qt, vt, at)
            # Forget the velocity filter: when the target next steps, it starts from the target's
            # velocity then, not from one left over from the last stepping spell (measured: a
            # 0.14 rad/s stale velocity lagged the tip by 3 mm at a stroke's start).
            self._v_smooth = None
        else:
            self._steer_velocity(qt, vt, at)
            return self._step(limited)
        setpoint = self._step(limited, previewing=inp.minimum_duration is not None)
        if setpoint is not None:
            return setpoint
        # The preview's plan ran long: time synchronization had stretched every joint to the
        # slowest one's plan (measured: an 11 ms catch-up became a 260 ms plan, re-planned every
        # tick, diverging 57 mrad on the elbow). Follow the target as a stepping one instead.
        self._stepping = STEPPING_HOLD
        inp.minimum_duration = None
        self._steer_velocity(qt, vt, at)
        return self._step(limited)

    def _steer_velocity(self, qt: Array, vt: Array, at: Array) -> None:
        """Set up a velocity-interface step towards a stepping target (a sensor's samples),
        aimed at the tick before."""
        inp = self._inp
        q_aim, v_aim, _ = self._previous if self._previous is not None else (qt, vt, at)
        self._previous = (qt, vt, at)
        # The target's velocity through a low-pass: a stepping target's is noisy too.
        self._v_smooth = (
            v_aim
            if self._v_smooth is None
            else self._v_smooth + self._v_alpha * (v_aim - self._v_smooth)
        )
        # The correction is kp·e near the target, and far from it no faster than a stop at half
        # the acceleration limit could brake (√(a·|e|)): a plain kp·e on a large error drives
        # the jerk-limited velocity loop into a limit cycle (measured: 0.22 rad after 3 s).
        e = q_aim - np.array(inp.current_position)
        brake = np.sqrt(self._a_max * np.abs(e))
        v_cmd = self._v_smooth + np.sign(e) * np.minimum(self.kp * np.abs(e), brake)
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.target_velocity = np.clip(v_cmd, -self._v_max, self._v_max).tolist()
        # Not the target's acceleration: a stepping target's is noise (5 rad/s² from 0.02 mm
        # steps, measured), and ruckig would chase it.
        inp.target_acceleration = self._zero

    @overload
    def _step(self, limited: bool) -> Setpoint: ...
    @overload
    def _step(self, limited: bool, *, previewing: bool) -> Setpoint | None: ...
    def _step(self, limited: bool, *, previewing: bool = False) -> Setpoint | None:
        """One ruckig update; None (nothing changed) when `previewing` and the plan came out
        longer than PREVIEW_STRETCH times the preview's minimum duration."""
        inp = self._inp
        try:
            result = self._otg.update(inp, self._out)
        except RuckigError as exc:  # ruckig raises on input it validates (a target past a limit)
            raise SetpointError(f"ruckig refused the setpoint update: {exc}".strip()) from exc
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise SetpointError(
                f"ruckig refused the setpoint update: {result} (target {inp.target_position})"
            )
        out = self._out
        if previewing and out.trajectory.duration > PREVIEW_STRETCH * inp.minimum_duration:
            return None
        out.pass_to_input(inp)
        return Setpoint(
            np.array(out.new_position),
            np.array(out.new_velocity),
            np.array(out.new_acceleration),
            StreamResult.FINISHED if result == ruckig.Result.Finished else StreamResult.WORKING,
            limited,
        )
