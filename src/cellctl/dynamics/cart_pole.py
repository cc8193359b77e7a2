"""The pendulum thesis's cart-pole: a belt-driven cart on a rail with end stops, a pendulum with a
tip mass, the thesis's frictions and its current-limited servo amplifier (seed 001).

Coordinates (the thesis's): x [m] the cart along the rail, positive to the right, 0 at the rail's
centre (the end stops at ±rail_length/2); θ [rad] the pendulum from upright, so θ = 0 (or 2π)
is the inverted equilibrium and θ = π hangs down. The tip mass m sits at distance l from the
pivot (a point mass: J = m·l² about the pivot). With F the belt's force on the cart,

    (M + m)·ẍ + m·l·cos θ·θ̈ − m·l·sin θ·θ̇² = F − F_f(x, ẋ)
    m·l·cos θ·ẍ + J·θ̈ − m·g·l·sin θ        = −τ_f(θ̇)

F = i·K_M/r (appendix A, eq. A.1) with the current i saturated by the amplifier. Stick-slip is
Karnopp's, as `cellctl.dynamics.axis` does it for one axis, here for both coordinates at once:
a coordinate at rest stays at rest while the force needed to hold it is within its breakaway.
The end stops are inelastic: the cart stops dead, and the pendulum keeps its generalized
momentum m·l·cos θ·ẋ + J·θ̇ through the impact (the stop pushes on the cart only).
Integration is semi-implicit Euler at a fixed step.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

from cellctl.effects import Coulomb, CoulombPosition, DragQuadratic, Effect, Viscous
from cellctl.errors import ConfigError

GRAVITY = 9.81  # [m/s²], the thesis's g (appendix E)
AIR_DENSITY = 1.2041  # [kg/m³], appendix F
DRAG_COEFFICIENT = 0.96  # [-], appendix F, a cylinder across the flow


def aero_drag_coefficient(
    rod_length: float, rod_width: float, mass_length: float, mass_width: float
) -> float:
    """k [N·m·s²/rad²] of the drag torque k·θ̇·|θ̇|, appendix F eqs. F.12–F.14:
    τ = 3/8·ρ·C_d·ω²·(w_rod·l_rod⁴ + w_mass·((l_rod + l_mass)⁴ − l_rod⁴))."""
    outer = (rod_length + mass_length) ** 4 - rod_length**4
    return (
        3.0
        / 8.0
        * AIR_DENSITY
        * DRAG_COEFFICIENT
        * (rod_width * rod_length**4 + mass_width * outer)
    )


# The pendulum's geometry for the drag estimate. Table 2.1 is lost from the extracted thesis; these
# are consistent with what survives: l_rod + l_m26g/2 = 0.2875 m (appendix E) with a 1 cm long
# 26 g mass gives l_rod = 0.2825 m; l_rod + l_mass/2 = 0.3345 m (the 251 g mass's centre, from the
# gravity torque 0.8236 N·m, eq. F.16) gives l_mass = 0.104 m; a 251 g steel cylinder that long
# is 19 mm wide; the rod 6 mm wide (a choice).
_ROD_LENGTH, _ROD_WIDTH, _MASS_LENGTH, _MASS_WIDTH = 0.2825, 0.006, 0.104, 0.019
AERO_DRAG_K = aero_drag_coefficient(_ROD_LENGTH, _ROD_WIDTH, _MASS_LENGTH, _MASS_WIDTH)
PENDULUM_COULOMB = 0.0030  # [N·m], appendix E.1
# v_p's value is lost with figure E.2. Chosen so that, as the thesis says (chapter 11, "Aerodynamic
# drag"), the drag torque overtakes the friction torque near 11 rad/s: c_p + b·11 = k·11².
PENDULUM_VISCOUS = (AERO_DRAG_K * 11.0**2 - PENDULUM_COULOMB) / 11.0  # [N·m·s/rad]


def cart_friction_position_fit() -> CoulombPosition:
    """The position-dependent cart Coulomb friction of appendix B.3, eqs. B.1–B.2, with q the
    distance from the left end stop [m] (the thesis resets its encoder there):
    moving right c_r(q) = 3.3015 − 3.5249·q, moving left |c_l(q)| = 3.6588 − 2.8709·q [N]."""
    return CoulombPosition(c0_pos=3.3015, c1_pos=-3.5249, c0_neg=3.6588, c1_neg=-2.8709)


@dataclass(frozen=True, kw_only=True)
class CartPoleParams:
    """The rig's frozen parameters, SI units. Sources (seed 001, the pendulum thesis):

    - tip_mass 0.251 kg, tip_distance from the gravity torque at the horizontal,
      m·g·l = 0.8236 N·m (appendix F, eq. F.16): l = 0.8236/(0.251·9.81) = 0.3345 m.
    - force_per_amp = K_M/r = 0.0934/0.03 = 3.1133 N/A (appendix A, eq. A.1).
    - current_max/current_min +11/−12 A: the amplifier's saturation (appendix C.1, C.2).
    - cart_friction: the position- and direction-dependent Coulomb fits (appendix B.3), their q
      the distance from the left end stop; no cart viscous term (appendix C: "negligible").
    - pendulum_friction: Coulomb 0.0030 N·m (appendix E.1), viscous (E.2, value chosen: see
      PENDULUM_VISCOUS), aerodynamic drag (appendix F, k from eqs. F.12–F.14).
    - cart_mass: NOT in the extracted text (table 2.1 is lost). 5 kg is a choice for a cart built
      for two pendulums (chapter 11, "Cart friction"), its belt and pulleys; it is the largest
      uncertainty of this model.
    - rail_length: NOT in the text either. 0.8 m between the stops: the thesis logs the cart at
      700 mm from its reset at the left end (appendix C.1), and its right-moving Coulomb fit stays
      positive up to 0.93 m.
    """

    cart_mass: float = 5.0  # [kg] M, the cart with what moves with it (belt, pulleys, rotor)
    tip_mass: float = 0.251  # [kg] m
    tip_distance: float = 0.8236 / (0.251 * GRAVITY)  # [m] l, pivot to the tip mass's centre
    gravity: float = GRAVITY  # [m/s²]
    force_per_amp: float = 0.0934 / 0.03  # [N/A] K_M/r
    current_max: float = 11.0  # [A] the amplifier's positive limit
    current_min: float = -12.0  # [A] its negative limit
    rail_length: float = 0.8  # [m] between the end stops
    cart_friction: tuple[Effect, ...] = (cart_friction_position_fit(),)  # q: from the left stop
    pendulum_friction: tuple[Effect, ...] = (
        Coulomb(PENDULUM_COULOMB),
        Viscous(PENDULUM_VISCOUS),
        DragQuadratic(AERO_DRAG_K),
    )

    def __post_init__(self) -> None:
        where = "cart-pole parameters"
        for name in ("cart_mass", "tip_mass", "tip_distance", "gravity", "force_per_amp"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"{where}: {name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.rail_length) and self.rail_length > 0.0):
            raise ConfigError(f"{where}: rail_length must be > 0 [m], got {self.rail_length!r}")
        if not self.current_min < 0.0 < self.current_max:
            raise ConfigError(
                f"{where}: need current_min < 0 < current_max [A], got "
                f"{self.current_min!r}, {self.current_max!r}"
            )
        for name in ("cart_friction", "pendulum_friction"):
            effects = tuple(getattr(self, name))
            object.__setattr__(self, name, effects)
            for e in effects:
                if not isinstance(e, Effect):
                    raise ConfigError(f"{where}: {name} holds {e!r}, not an effect term")

    @property
    def pendulum_inertia(self) -> float:
        """J [kg·m²] about the pivot: the tip as a point mass."""
        return self.tip_mass * self.tip_distance**2

    @property
    def half_rail(self) -> float:
        """[m] the end stops are at ±half_rail."""
        return 0.5 * self.rail_length

    def with_tip_mass_change(self, delta: float) -> CartPoleParams:
        """The rig with `delta` [kg] added to the tip mass (negative: removed), its centre kept
        where it was (the thesis's robustness runs, section 10.3)."""
        mass = self.tip_mass + delta
        if not mass > 0.0:
            raise ConfigError(f"tip mass change {delta} kg leaves {mass} kg; it must stay > 0")
        return dataclasses.replace(self, tip_mass=mass)

    def force(self, current: float) -> float:
        """F [N] on the cart for a commanded current [A], after the amplifier's saturation."""
        return self.force_per_amp * min(max(current, self.current_min), self.current_max)

    def pendulum_energy(self, theta: float, theta_dot: float) -> float:
        """E_p [J] = ½·J·θ̇² + m·g·l·(cos θ − 1): 0 at upright rest, −2·m·g·l hanging at rest."""
        mgl = self.tip_mass * self.gravity * self.tip_distance
        return 0.5 * self.pendulum_inertia * theta_dot**2 + mgl * (math.cos(theta) - 1.0)


class CartPoleState(NamedTuple):
    """The rig's state."""

    x: float  # [m] cart position, 0 at the rail's centre, + to the right
    theta: float  # [rad] pendulum angle from upright (π: hanging), not wrapped
    x_dot: float  # [m/s]
    theta_dot: float  # [rad/s]


def _sum_terms(effects: Sequence[Effect], q: float, v: float) -> float:
    return sum((float(e.torque(q, v)) for e in effects), 0.0)


def _breakaway(effects: Sequence[Effect], q: float, direction: float) -> float:
    return sum((float(e.breakaway(q, direction)) for e in effects), 0.0)


def _at_rest(effects: Sequence[Effect], q: float, direction: float) -> float:
    return sum((float(e.at_rest_torque(q, direction)) for e in effects), 0.0)


class CartPolePlant:
    """The simulated rig at the fixed step `dt` [s]; `step(current)` advances one step.

    `contact` says whether the cart has touched an end stop since the last `clear_contact()`;
    `contacts` counts the impacts.
    """

    def __init__(self, params: CartPoleParams, *, dt: float = 1e-3) -> None:
        if not (math.isfinite(dt) and 0.0 < dt <= 0.01):
            raise ConfigError(f"cart-pole plant: dt must be in (0, 0.01] s, got {dt!r}")
        self.params = params
        self.dt = dt
        self.state = CartPoleState(0.0, math.pi, 0.0, 0.0)
        self.force = 0.0  # [N] applied over the last step, after saturation
        self.contact = False
        self.contacts = 0
        self.time = 0.0  # [s] simulated

    def reset(self, state: CartPoleState) -> None:
        """Start from `state` (the cart clamped onto the rail)."""
        h = self.params.half_rail
        self.state = CartPoleState(
            min(max(state.x, -h), h), state.theta, state.x_dot, state.theta_dot
        )
        self.force = 0.0
        self.contact = False
        self.contacts = 0
        self.time = 0.0

    def clear_contact(self) -> None:
        self.contact = False

    def step(
        self, current: float, *, cart_force: float = 0.0, pendulum_torque: float = 0.0
    ) -> CartPoleState:
        """One dt with the amplifier commanded `current` [A], and optionally a disturbance
        force [N] on the cart and torque [N·m] on the pendulum (`cart_pole_disturbance`) held
        over the step; the state after it."""
        p, dt = self.params, self.dt
        x, th, xd, thd = self.state
        force = p.force(current)
        ax, ath = self._accelerations(x, th, xd, thd, force + cart_force, torque=pendulum_torque)
        xd1, thd1 = xd + ax * dt, thd + ath * dt
        # A Coulomb coordinate whose velocity reaches or crosses zero within the step stops there;
        # the next step decides whether it breaks away again.
        if xd != 0.0 and xd * xd1 <= 0.0 and p.cart_friction:
            xd1 = 0.0
        if thd != 0.0 and thd * thd1 <= 0.0 and p.pendulum_friction:
            thd1 = 0.0
        x1, th1 = x + xd1 * dt, th + thd1 * dt
        h = p.half_rail
        if abs(x1) >= h and (x1 > 0.0) == (xd1 > 0.0) and xd1 != 0.0:
            x1 = math.copysign(h, x1)
            # the stop's impulse acts on the cart only: m·l·cos θ·ẋ + J·θ̇ is kept
            thd1 += p.tip_mass * p.tip_distance * math.cos(th1) * xd1 / p.pendulum_inertia
            xd1 = 0.0
            self.contact = True
            self.contacts += 1
        elif abs(x1) > h:
            x1 = math.copysign(h, x1)
        self.state = CartPoleState(x1, th1, xd1, thd1)
        self.force = force
        self.time += dt
        return self.state

    def _accelerations(
        self, x: float, th: float, xd: float, thd: float, force: float, *, torque: float = 0.0
    ) -> tuple[float, float]:
        """(ẍ, θ̈) for the force [N] on the cart and the external torque [N·m] on the pendulum,
        with stick-slip: a coordinate at rest is held while its holding force is within its
        breakaway, else released with friction at its v → 0⁺ value."""
        p = self.params
        m, arm, J = p.tip_mass, p.tip_distance, p.pendulum_inertia
        s, c = math.sin(th), math.cos(th)
        q_cart = x + p.half_rail  # the friction fits' coordinate: from the left stop
        f_cart = _sum_terms(p.cart_friction, q_cart, xd) if xd != 0.0 else 0.0
        f_pend = _sum_terms(p.pendulum_friction, th, thd) if thd != 0.0 else 0.0
        # Right-hand sides without friction of the coordinates at rest.
        rx = force + m * arm * s * thd * thd
        rth = m * p.gravity * arm * s + torque
        held_x, held_th = xd == 0.0, thd == 0.0
        for _ in range(3):
            if held_x and held_th:
                ax, ath = 0.0, 0.0
                need_x, need_th = rx, rth
            elif held_x:
                ax, ath = 0.0, (rth - f_pend) / J
                need_x, need_th = rx - m * arm * c * ath, 0.0
            elif held_th:
                ax, ath = (rx - f_cart) / (p.cart_mass + m), 0.0
                need_x, need_th = 0.0, rth - m * arm * c * ax
            else:
                a11, a12, a22 = p.cart_mass + m, m * arm * c, J
                b1, b2 = rx - f_cart, rth - f_pend
                det = a11 * a22 - a12 * a12
                return (a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det
            released = False
            if held_x and abs(need_x) > _breakaway(
                p.cart_friction, q_cart, math.copysign(1, need_x)
            ):
                held_x, released = False, True
                f_cart = _at_rest(p.cart_friction, q_cart, math.copysign(1.0, need_x))
            if held_th and abs(need_th) > _breakaway(
                p.pendulum_friction, th, math.copysign(1.0, need_th)
            ):
                held_th, released = False, True
                f_pend = _at_rest(p.pendulum_friction, th, math.copysign(1.0, need_th))
            if not released:
                return ax, ath
        return ax, ath

    def advance(self, current: float, duration: float) -> CartPoleState:
        """Hold `current` [A] for `duration` [s] (a whole number of steps, rounded)."""
        for _ in range(max(1, round(duration / self.dt))):
            self.step(current)
        return self.state


def upright_linearization(params: CartPoleParams) -> tuple[list[list[float]], list[float]]:
    """(A, B) of ż = A·z + B·F at the upright equilibrium, z = (x, θ, ẋ, θ̇), F [N], frictionless."""
    m, arm, J, M, g = (
        params.tip_mass,
        params.tip_distance,
        params.pendulum_inertia,
        params.cart_mass,
        params.gravity,
    )
    det = (M + m) * J - (m * arm) ** 2
    # ẍ = (J·F − m·l·m·g·l·θ)/det ; θ̈ = ((M + m)·m·g·l·θ − m·l·F)/det
    A = [
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, -m * arm * m * g * arm / det, 0.0, 0.0],
        [0.0, (M + m) * m * g * arm / det, 0.0, 0.0],
    ]
    B = [0.0, 0.0, J / det, -m * arm / det]
    return A, B
