"""The rig's two relative optical encoders: counts of the cart's motor and of the pendulum's joint.

The thesis reads both positions as whole encoder counts, and finds the measurement noise below
one count (appendix G): what a controller sees is the true position quantized, nothing more. The
encoders are relative: `reset` (the Arduino's `r` command) zeroes the counters where the rig is,
and the reading assumes the rig was then where the thesis resets it (chapter 9 and appendix H):
the cart against the left end stop and the pendulum hanging, θ = π. A pendulum not hanging
straight when reset carries its error into every reading, as appendix H shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cellctl.dynamics.cart_pole import CartPoleParams, CartPoleState
from cellctl.errors import ConfigError


@dataclass(frozen=True, kw_only=True)
class EncoderSpec:
    """Counts per revolution of each encoder. The thesis does not give them in the surviving
    text; 2000 (a 500-line quadrature encoder, the usual option on a maxon motor, whose motor and
    amplifier the rig uses) is the choice for both: 94.2 µm of cart travel on the 3 cm pulley and
    3.14 mrad of pendulum angle per count."""

    cart_counts_per_rev: int = 2000
    pendulum_counts_per_rev: int = 2000
    pulley_radius: float = 0.03  # [m] the belt's pulley, appendix A (r in eq. A.1)

    def __post_init__(self) -> None:
        for name in ("cart_counts_per_rev", "pendulum_counts_per_rev"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                raise ConfigError(f"encoders: {name} must be a whole number > 0, got {value!r}")
        if not self.pulley_radius > 0.0:
            raise ConfigError(f"encoders: pulley_radius must be > 0 [m], got {self.pulley_radius}")

    @property
    def cart_resolution(self) -> float:
        """[m] per count."""
        return 2.0 * math.pi * self.pulley_radius / self.cart_counts_per_rev

    @property
    def angle_resolution(self) -> float:
        """[rad] per count."""
        return 2.0 * math.pi / self.pendulum_counts_per_rev


class Encoders:
    """The counters of one rig; `read` gives the quantized (x, θ) in the model's coordinates."""

    def __init__(self, spec: EncoderSpec, params: CartPoleParams) -> None:
        self.spec = spec
        self.x_at_reset = -params.half_rail  # [m] where the reading assumes the cart was reset
        self.theta_at_reset = math.pi  # [rad] hanging
        self._x0 = self.x_at_reset
        self._theta0 = self.theta_at_reset

    def reset(self, state: CartPoleState) -> None:
        """Zero both counters at the rig's true state (the `r` command)."""
        self._x0, self._theta0 = state.x, state.theta

    def counts(self, state: CartPoleState) -> tuple[int, int]:
        """The counters' values: whole counts since the reset."""
        s = self.spec
        return (
            math.floor((state.x - self._x0) / s.cart_resolution + 0.5),
            math.floor((state.theta - self._theta0) / s.angle_resolution + 0.5),
        )

    def read(self, state: CartPoleState) -> tuple[float, float]:
        """(x [m], θ [rad]) as the controller has them: reset position plus counts."""
        cx, ct = self.counts(state)
        return (
            self.x_at_reset + cx * self.spec.cart_resolution,
            self.theta_at_reset + ct * self.spec.angle_resolution,
        )
