"""The thesis's three energy-based swing-up laws (section 7.3), from hanging rest to the
heteroclinic orbit where the catch trigger hands over to a stabiliser.

All three keep the cart near its reference with a PD term and are designed on the frictionless
model; the friction feedforward is added after them by the loop.

- *Pendulum energy* (7.3.2): the cart acceleration ẍ = −(k_E·Ẽ + k_I·∫Ẽ)·θ̇·cos θ pumps the
  pendulum's energy E_p toward its upright value (Ẽ = E_ref − E_p), since dE_p/dt = −m·l·cos θ·θ̇·ẍ
  without friction; the integral makes up for the energy friction takes (chapter 10).
- *Sign-based* (7.3.3): the same direction of push at a fixed force, F = −F_s·sgn(Ẽ·θ̇·cos θ),
  with no integral action: it switches between ±F_s (figure 10.1).
- *Full energy* (7.3.1): the Lyapunov design on the whole system's energy E (cart and pendulum)
  with the cart's position and velocity in the same function,
  V = ½·k_E·Ẽ² + ½·k_v·ẋ² + ½·k_x·x̃², whose derivative the force makes −k_d·ẋ², plus the same
  integral heuristic on the energy error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cellctl.control.pendulum_common import force_for_cart_acceleration, saturate
from cellctl.dynamics.cart_pole import CartPoleParams
from cellctl.estimation.cart_pole_ekf import EkfEstimate


@dataclass(frozen=True, kw_only=True)
class PendulumEnergyGains:
    k_energy: float = 6.0  # [m/s² per J per rad/s]
    k_integral: float = 4.0  # [m/s² per J·s per rad/s]
    integral_limit: float = 0.5  # [J·s] anti-windup bound of ∫Ẽ
    accel_limit: float = 4.0  # [m/s²] of the pumping term
    k_x: float = 6.0  # [1/s²] cart centring
    k_v: float = 4.0  # [1/s]
    energy_margin: float = 0.0  # [J] aim this far above E_p = 0


class PendulumEnergySwingUp:
    name = "pendulum_energy"

    def __init__(self, params: CartPoleParams, gains: PendulumEnergyGains | None = None) -> None:
        self.params = params
        self.gains = gains or PendulumEnergyGains()
        self._integral = 0.0
        self.dt = 0.005

    def reset(self) -> None:
        self._integral = 0.0

    def force(self, estimate: EkfEstimate, x_ref: float) -> float:
        g, p, z = self.gains, self.params, estimate.state
        error = g.energy_margin - p.pendulum_energy(z.theta, z.theta_dot)
        self._integral = saturate(self._integral + error * self.dt, g.integral_limit)
        pump = -(g.k_energy * error + g.k_integral * self._integral) * z.theta_dot
        pump *= math.cos(z.theta)
        a = saturate(pump, g.accel_limit) - g.k_x * (z.x - x_ref) - g.k_v * z.x_dot
        return force_for_cart_acceleration(p, z.theta, z.theta_dot, a)


@dataclass(frozen=True, kw_only=True)
class SignBasedGains:
    push: float = 10.0  # [N] F_s: the thesis's controller output switches between ±10
    k_x: float = 20.0  # [N/m] cart centring
    k_v: float = 12.0  # [N·s/m]
    energy_margin: float = 0.0  # [J]


class SignBasedSwingUp:
    name = "sign_based"

    def __init__(self, params: CartPoleParams, gains: SignBasedGains | None = None) -> None:
        self.params = params
        self.gains = gains or SignBasedGains()

    def reset(self) -> None:
        pass

    def force(self, estimate: EkfEstimate, x_ref: float) -> float:
        g, p, z = self.gains, self.params, estimate.state
        error = g.energy_margin - p.pendulum_energy(z.theta, z.theta_dot)
        direction = error * z.theta_dot * math.cos(z.theta)
        push = -g.push * (0.0 if direction == 0.0 else math.copysign(1.0, direction))
        return push - g.k_x * (z.x - x_ref) - g.k_v * z.x_dot


@dataclass(frozen=True, kw_only=True)
class FullEnergyGains:
    k_energy: float = 1.0  # [1/J²] weight of Ẽ in V
    k_v: float = 14.0  # [1/(m/s)²]: must exceed Δ·k_E·2·m·g·l for V's force to stay defined
    k_x: float = 20.0  # [1/m²]
    k_d: float = 10.0  # [s/m²] the dissipation V's derivative is made to have
    k_integral: float = 5.0  # [1/s] integral heuristic on the energy error
    integral_limit: float = 3.0  # [J·s]
    force_limit: float = 30.0  # [N]
    energy_margin: float = 0.0  # [J]
    min_denominator_share: float = 0.08  # [-] of k_v


class FullEnergySwingUp:
    name = "full_energy"

    def __init__(self, params: CartPoleParams, gains: FullEnergyGains | None = None) -> None:
        self.params = params
        self.gains = gains or FullEnergyGains()
        self._integral = 0.0
        self.dt = 0.005

    def reset(self) -> None:
        self._integral = 0.0

    def energy(self, estimate: EkfEstimate) -> float:
        """E [J]: the cart's and the pendulum's kinetic energy and the pendulum's potential,
        0 with the pendulum upright and everything at rest."""
        p, z = self.params, estimate.state
        m, arm = p.tip_mass, p.tip_distance
        cart = (
            0.5 * (p.cart_mass + m) * z.x_dot**2
            + m * arm * math.cos(z.theta) * z.x_dot * z.theta_dot
        )
        return cart + p.pendulum_energy(z.theta, z.theta_dot)

    def force(self, estimate: EkfEstimate, x_ref: float) -> float:
        g, p, z = self.gains, self.params, estimate.state
        m, arm, J = p.tip_mass, p.tip_distance, p.pendulum_inertia
        s, c = math.sin(z.theta), math.cos(z.theta)
        error = self.energy(estimate) - g.energy_margin  # Ẽ = E − E_ref
        self._integral = saturate(self._integral + error * self.dt, g.integral_limit)
        e_eff = error + g.k_integral * self._integral
        # ẍ = (F + N)/Δ on the frictionless model, with
        delta = p.cart_mass + m - (m * arm * c) ** 2 / J
        n = m * arm * s * z.theta_dot**2 - m * arm * c * m * p.gravity * arm * s / J
        # dV/dt = ẋ·(k_E·Ẽ·F + k_v·(F + N)/Δ + k_x·x̃) := −k_d·ẋ²
        denominator = g.k_v + delta * g.k_energy * e_eff
        numerator = -(g.k_v * n + delta * (g.k_x * (z.x - x_ref) + g.k_d * z.x_dot))
        # The integral heuristic drives the denominator toward 0, where the pumping is strongest;
        # it is kept at a share of k_v so that the law stays defined.
        denominator = max(denominator, g.min_denominator_share * g.k_v)
        return saturate(numerator / denominator, g.force_limit)
