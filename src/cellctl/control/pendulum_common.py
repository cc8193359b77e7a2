"""What every pendulum controller shares: the wrapped angle, the controller interface, and the
model's collocated map from a wanted cart acceleration to the force that gives it.

A controller maps the EKF's estimate to a force F [N] on the cart, before the friction
feedforward (section 6.3) adds its share; the loop turns the sum into the amplifier's current.
"""

from __future__ import annotations

import math
from typing import Protocol

from cellctl.dynamics.cart_pole import CartPoleParams
from cellctl.estimation.cart_pole_ekf import EkfEstimate


def wrap_angle(theta: float) -> float:
    """θ_w in (−π, π]: the pendulum's angle from upright however many turns it made (section
    9.1: without it a revolution before the catch reads as a 2π error)."""
    w = math.remainder(theta, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


class PendulumController(Protocol):
    """A swing-up law or a stabiliser. `reset` clears its integrators (on every switch)."""

    name: str

    def reset(self) -> None: ...

    def force(self, estimate: EkfEstimate, x_ref: float) -> float:
        """F [N] for the estimate, with the cart's reference x_ref [m]."""
        ...


def force_for_cart_acceleration(
    params: CartPoleParams, theta: float, theta_dot: float, x_ddot: float
) -> float:
    """F [N] that gives the frictionless model the cart acceleration ẍ [m/s²] (collocated
    partial feedback linearization: the pendulum's θ̈ follows from its own equation)."""
    m, arm, J = params.tip_mass, params.tip_distance, params.pendulum_inertia
    s, c = math.sin(theta), math.cos(theta)
    theta_ddot = (m * params.gravity * arm * s - m * arm * c * x_ddot) / J
    return (params.cart_mass + m) * x_ddot + m * arm * c * theta_ddot - m * arm * s * theta_dot**2


def saturate(value: float, limit: float) -> float:
    """value clipped to ±limit."""
    return min(max(value, -limit), limit)
