"""One axis's servo: feedback on the encoder's error, friction cancellation, model feedforward.

    u [V] = (C(z)·e + τ_ff) / gain + u_c·sgn(e),   e = q_ref − q_measured

- C(z): the feedback, a lead (lead.py) or a plain proportional gain, in [N·m/rad].
- τ_ff = J·q̈_ref + friction(q̇_ref) + gravity(q_ref), from the controller's model (it does not
  know the true rig's friction or inertia).
- u_c·sgn(e): the report's friction cancellation (§5.2: "0.6 V multiplied by the sign of the error
  added to the input voltage"); within `deadband` [rad] of the reference it is off, so encoder
  counts flickering across the setpoint do not chatter the amplifier.

The output is clipped to the amplifier's range and says whether it was (ruckig's servo-tick
shape: what was commanded, and whether anything saturated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from cellctl.control.juggler.lead import DiscreteFilter, Lead
from cellctl.effects import AxisModel


@dataclass(frozen=True, kw_only=True)
class ServoGains:
    """One axis's servo settings."""

    lead: Lead | None = None  # feedback C(s) [N·m/rad]; None: proportional `kp`
    kp_volts: float = 0.0  # [V/rad] proportional feedback when lead is None
    cancel_volts: float = 0.0  # [V] friction cancellation u_c
    deadband: float = 0.0  # [rad] no cancellation within this error
    feedforward: bool = True


class ServoOutput(NamedTuple):
    u: float  # [V] commanded
    feedback: float  # [N·m]
    feedforward: float  # [N·m]
    saturated: bool  # clipped to the amplifier's range


class AxisServo:
    """The servo of one axis at the period dt [s] with the amplifier range ±volts [V]."""

    def __init__(self, gains: ServoGains, dt: float, volts: float) -> None:
        self.gains = gains
        self.volts = volts
        self._filter: DiscreteFilter | None = gains.lead.discrete(dt) if gains.lead else None

    def reset(self) -> None:
        if self._filter is not None:
            self._filter.reset(0.0)

    def update(
        self, model: AxisModel, q_ref: float, v_ref: float, a_ref: float, q_measured: float
    ) -> ServoOutput:
        """The command for this tick, `model` the controller's model of the axis right now."""
        g = self.gains
        e = q_ref - q_measured
        fb = self._filter.step(e) if self._filter is not None else g.kp_volts * model.gain * e
        ff = 0.0
        if g.feedforward:
            ff = model.inertia * a_ref + float(model.force_torque(q_ref, v_ref))
        u = (fb + ff) / model.gain
        if g.cancel_volts and abs(e) > g.deadband:
            u += math.copysign(g.cancel_volts, e)
        clipped = max(-self.volts, min(self.volts, u))
        return ServoOutput(clipped, fb, ff, clipped != u)
