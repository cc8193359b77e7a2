"""The Arduino's 5 ms loop (section 9.2, figure 9.2) as a pure function of its inputs: read the
encoders, estimate, let the active controller and the feedforward compute a force, and write it
to the amplifier as the DAC's integer setpoint. The emulator runs exactly this behind its serial
port, and the campaign runs it in-process, so both report what the firmware would.

The setpoint is an integer: current = setpoint · 0.0056605 A (appendix A, eq. A.2), within the
DAC's 12 bits around its zero-current offset 1953 (appendix A.1): −1953 … +2142.
"""

from __future__ import annotations

from typing import NamedTuple

from cellctl.control.pendulum_supervisor import Mode, Supervisor
from cellctl.dynamics.cart_pole import CartPoleParams
from cellctl.estimation.cart_pole_ekf import CartPoleEkf, EkfEstimate

AMPS_PER_SETPOINT = 0.0056605  # [A] per DAC step, eq. A.2
DAC_OFFSET = 1953  # the DAC value of zero current (appendix A.1)
SETPOINT_MIN, SETPOINT_MAX = -DAC_OFFSET, 4095 - DAC_OFFSET
LOOP_PERIOD = 0.005  # [s]


class LoopOutput(NamedTuple):
    estimate: EkfEstimate
    setpoint: int  # the DAC's integer, 0 with the control off
    current: float  # [A] setpoint · 0.0056605 (before the amplifier's own saturation)
    mode: Mode
    force: float  # [N] the force asked for (controller + feedforward), before quantizing
    feedforward: float  # [N]


class PendulumLoop:
    """One rig's firmware state: the EKF, the supervisor, the force applied last period."""

    def __init__(self, params: CartPoleParams, supervisor: Supervisor, ekf: CartPoleEkf) -> None:
        self.params = params  # the nominal model the controllers were designed on
        self.supervisor = supervisor
        self.ekf = ekf
        self._applied_force = 0.0  # [N] what the amplifier gave last period, as the EKF input

    def reset(self, x: float, theta: float) -> None:
        """The `r` command: the EKF restarts at rest at the given reading."""
        self.ekf.reset(x, theta)
        self._applied_force = 0.0

    def step(self, x_meas: float, theta_meas: float) -> LoopOutput:
        # The EKF's model is frictionless; the cart friction the feedforward expects at the last
        # estimate is taken off the applied force, so the model is not pushed by the share of
        # the force that only overcomes friction (the feedforward's, in the commanded force).
        z = self.ekf.z
        friction = self.supervisor.feedforward.force(float(z[0]), float(z[2]), 0.0)
        estimate = self.ekf.update(x_meas, theta_meas, self._applied_force - friction)
        out = self.supervisor.update(estimate)
        if out.mode is Mode.OFF:
            setpoint = 0
        else:
            wanted = out.force / self.params.force_per_amp / AMPS_PER_SETPOINT
            setpoint = int(min(max(round(wanted), SETPOINT_MIN), SETPOINT_MAX))
        current = setpoint * AMPS_PER_SETPOINT
        self._applied_force = self.params.force(current)
        return LoopOutput(estimate, setpoint, current, out.mode, out.force, out.feedforward)
