"""One controller active at a time (chapter 6, section 9.1): the catch trigger hands the swing-up
over to the stabiliser, and a pendulum that falls out of the stabiliser's reach goes back to
swinging up. The friction feedforward (section 6.3) is added to whichever controller is active.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

from cellctl.control.pendulum_common import PendulumController, wrap_angle
from cellctl.control.pendulum_stabilisers import LqgStabiliser, PidStabiliser, SmcStabiliser
from cellctl.control.pendulum_swing_up import (
    FullEnergySwingUp,
    PendulumEnergySwingUp,
    SignBasedSwingUp,
)
from cellctl.dynamics.cart_pole import CartPoleParams
from cellctl.effects import CoulombAsymmetric, Effect
from cellctl.errors import ConfigError
from cellctl.estimation.cart_pole_ekf import EkfEstimate

SWING_UPS: dict[str, Callable[[CartPoleParams], PendulumController]] = {
    "full_energy": FullEnergySwingUp,
    "pendulum_energy": PendulumEnergySwingUp,
    "sign_based": SignBasedSwingUp,
}
STABILISERS: dict[str, Callable[[CartPoleParams], PendulumController]] = {
    "pid": PidStabiliser,
    "lqg": LqgStabiliser,
    "smc": SmcStabiliser,
}


def swing_up_named(name: str, params: CartPoleParams) -> PendulumController:
    try:
        return SWING_UPS[name](params)
    except KeyError:
        raise ConfigError(
            f"swing-up {name!r} unknown; choose from {', '.join(SWING_UPS)}"
        ) from None


def stabiliser_named(name: str, params: CartPoleParams) -> PendulumController:
    try:
        return STABILISERS[name](params)
    except KeyError:
        raise ConfigError(
            f"stabiliser {name!r} unknown; choose from {', '.join(STABILISERS)}"
        ) from None


class Mode(enum.IntEnum):
    """Which controller drives the cart; the value is the log lines' and rig_state's index."""

    OFF = 0
    SWING_UP = 1
    STABILISE = 2


@dataclass(frozen=True, kw_only=True)
class CatchTrigger:
    """Hand over to the stabiliser when |θ_w| ≤ angle and |E_p − E_ref| ≤ energy (section 6.4);
    the chapter 11 note that the stabilisers struggle with catch angles under ±10° sets the
    default wider than that."""

    angle: float = math.radians(20.0)  # [rad]
    energy: float = 0.25  # [J], 15 % of the 1.65 J the nominal pendulum needs from hanging
    drop_angle: float = math.radians(40.0)  # [rad] beyond it the stabiliser has lost it

    def catches(self, params: CartPoleParams, estimate: EkfEstimate) -> bool:
        z = estimate.state
        near = abs(wrap_angle(z.theta)) <= self.angle
        return near and abs(params.pendulum_energy(z.theta, z.theta_dot)) <= self.energy


@dataclass(frozen=True, kw_only=True)
class FrictionFeedforward:
    """F_ff [N] added to the controller's force: the cart friction model at the estimated
    velocity; below `v_min` (where the estimate's sign is noise) the breakaway level in the
    direction the controller pushes, times `static_share`. The default model is the thesis's
    implemented one (section 9.2.1): directional Coulomb tuned to 3.3 N right and 2.8 N left,
    scaled by `share`."""

    effects: tuple[Effect, ...] = (CoulombAsymmetric(fc_pos=3.3, fc_neg=2.8),)
    share: float = 1.0  # [-] of the model's level fed forward
    v_min: float = 0.01  # [m/s]
    static_share: float = 0.0  # [-]
    half_rail: float = 0.4  # [m] the model's q is measured from the left end stop

    def force(self, x: float, x_dot: float, command: float) -> float:
        q = x + self.half_rail
        if abs(x_dot) >= self.v_min:
            level = sum((float(e.torque(q, x_dot)) for e in self.effects), 0.0)
            return self.share * level
        if command == 0.0 or self.static_share == 0.0:
            return 0.0
        d = math.copysign(1.0, command)
        rest = sum((float(e.at_rest_torque(q, d)) for e in self.effects), 0.0)
        return self.static_share * self.share * rest


class SupervisorOutput(NamedTuple):
    force: float  # [N] the active controller's plus the feedforward
    mode: Mode
    feedforward: float  # [N] its share


class Supervisor:
    """The state machine: OFF → SWING_UP → (catch) → STABILISE → (drop) → SWING_UP."""

    def __init__(
        self,
        params: CartPoleParams,
        swing_up: PendulumController,
        stabiliser: PendulumController,
        *,
        trigger: CatchTrigger | None = None,
        feedforward: FrictionFeedforward | None = None,
        x_ref: float = 0.0,
    ) -> None:
        self.params = params
        self.swing_up = swing_up
        self.stabiliser = stabiliser
        self.trigger = trigger or CatchTrigger()
        self.feedforward = feedforward or FrictionFeedforward(half_rail=params.half_rail)
        self.x_ref = x_ref
        self.mode = Mode.OFF
        self.catches = 0
        self.drops = 0

    def enable(self, on: bool) -> None:
        """Control on (swinging up, or straight to the stabiliser if already caught) or off."""
        if not on:
            self.mode = Mode.OFF
        elif self.mode is Mode.OFF:
            self.swing_up.reset()
            self.mode = Mode.SWING_UP

    def set_controllers(
        self, swing_up: PendulumController | None, stabiliser: PendulumController | None
    ) -> None:
        if swing_up is not None:
            self.swing_up = swing_up
        if stabiliser is not None:
            self.stabiliser = stabiliser

    def update(self, estimate: EkfEstimate) -> SupervisorOutput:
        if self.mode is Mode.OFF:
            return SupervisorOutput(0.0, Mode.OFF, 0.0)
        if self.mode is Mode.SWING_UP and self.trigger.catches(self.params, estimate):
            self.stabiliser.reset()
            self.mode = Mode.STABILISE
            self.catches += 1
        elif (
            self.mode is Mode.STABILISE
            and abs(wrap_angle(estimate.state.theta)) > self.trigger.drop_angle
        ):
            self.swing_up.reset()
            self.mode = Mode.SWING_UP
            self.drops += 1
        active = self.stabiliser if self.mode is Mode.STABILISE else self.swing_up
        command = active.force(estimate, self.x_ref)
        z = estimate.state
        ff = self.feedforward.force(z.x, z.x_dot, command)
        return SupervisorOutput(command + ff, self.mode, ff)


def names_valid(
    names: Sequence[str], known: Sequence[str], what: str, where: str
) -> tuple[str, ...]:
    """`names` as a tuple if each is one of `known`, else a ConfigError naming where."""
    for n in names:
        if n not in known:
            raise ConfigError(f"{where}: {what} {n!r} unknown; choose from {', '.join(known)}")
    return tuple(names)
