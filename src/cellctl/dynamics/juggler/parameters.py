"""The juggler's numbers, from the "Automated Juggler" report (seed 000), and its two axis models.

Every value cites where it comes from. Where the report is silent or contradicts itself the
choice is written beside the value; docs/juggler.md lists them together.

Both axes follow plant-model.md, referred to the load (the arm's shaft), q in [rad]:

    J · q̈ = τ_act − friction(q̇) − gravity(q),   τ_act = line(gain · u, q̇)

with u the amplifier's input [V] and gain = N · Nm · KT · KA (Table 2).

Tilt angle: 0 with the arm hanging straight down, π/2 horizontal (the report's convention: its
control signal starts hanging and releases at π/2). Pan angle: 0 with the arm along +x of the rig
frame (geometry.py).

The speed-torque line (Fig. 12, Eq. 10; Appendix F draws it as speed = 24.1 − 24.1/0.83 · τ) is
the gearbox output's: stall 0.83 N·m (KT · Nm · 1 A, the ±10 V amplifier range, gives 0.850 N·m),
no-load 24.1 rad/s. Referred through each axis's belt gear N it becomes a TorqueSaturation of
tau_max = 0.83 · N, v_max = 24.1 / N: for the pan (N = 4) that is 6.03 rad/s, the report's
"maximum speed of pan motor 6.0 rad/s" (Table 1), which is what pins this reading down.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from cellctl.effects import (
    AxisModel,
    CoulombAsymmetric,
    Effect,
    Gravity,
    TorqueSaturation,
    Viscous,
    ViscousPower,
)
from cellctl.errors import ConfigError

G = 9.81  # [m/s²] Appendix D (params.m)


def power_law_matching_line(slope: float, v_low: float, v_high: float, delta: float) -> float:
    """The coefficient b of b·|v|^delta whose least-squares line over [v_low, v_high] has `slope`.

    The report fitted straight lines to its tilt step sweep over the moving speeds (Appendix E:
    min_ssw = 0.1, max_ssw = 12 rad/s) and got 0.0436 N·m·s/rad (Table 3) before finding that
    the friction grows as |v|^1.7 (§5.1) — it never gave the power law's coefficient. Taking b
    so that the same line fit of the power law returns Table 3's slope keeps both findings.
    """
    if not (0.0 <= v_low < v_high and delta > 0.0):
        raise ConfigError(
            f"power-law fit: need 0 ≤ v_low < v_high and delta > 0 ({v_low}, {v_high})"
        )
    v = np.linspace(v_low, v_high, 500)
    design = np.column_stack([np.ones_like(v), v])
    _, line_slope = np.linalg.lstsq(design, v**delta, rcond=None)[0]
    return float(slope / line_slope)


@dataclass(frozen=True, kw_only=True)
class RigParameters:
    """The rig's parameters in SI units, the report's values by default."""

    g: float = G  # [m/s²]
    # geometry (Table 1; §7 for the offset)
    throw_radius: float = 0.7908  # [m] ball (cradle centre) to the tilt axis, Table 1
    arm_length: float = 0.7400  # [m] the throwing rod, Table 1 (drawn by the viewer)
    cradle_diameter: float = 0.1016  # [m] the catching hoop (4 in), Table 1
    pan_offset: float = 0.2  # [m] the arm's plane off the pan axis, §7 ("about 0.2 m")
    # ball (Appendix D, params.m: a bouncing rubber ball)
    ball_mass: float = 5.42e-3  # [kg]
    ball_drag: float = 0.0  # [1/m] k of a = −k|v|v (ρ·Cd·A/(2m)); 0: the report's drag-free ball
    # drive train (Table 2) and amplifier range
    tilt_gear: float = 1.5  # [1] N, 3:2 belt, Table 2
    pan_gear: float = 4.0  # [1] N, 4:1 belt, Table 2
    internal_reduction: float = 19.5  # [1] Nm, Table 2
    torque_constant: float = 4.36e-2  # [N·m/A] KT, Table 2
    amplifier_gain: float = 0.1  # [A/V] KA, Table 2
    voltage_limit: float = 10.0  # [V] assumed DAC range: KT·Nm·KA·10 V ≈ the line's 0.83 N·m
    gearbox_stall_torque: float = 0.83  # [N·m] Fig. 12 line at zero speed (Appendix F)
    gearbox_no_load_speed: float = 24.1  # [rad/s] Fig. 12 line at zero torque (Appendix F)
    # maximum speeds (Table 1), limits of their own beside the line: the line alone allows the
    # tilt 24.1 / 1.5 = 16.07 rad/s at no load; the pan's 6.0 is the line's 6.03
    tilt_max_speed: float = 12.8  # [rad/s] Table 1, "maximum speed of tilt motor"
    pan_max_speed: float = 6.0  # [rad/s] Table 1, "maximum speed of pan motor"
    # inertia (Table 1: the tilt value is body B of Appendix D, the ball included)
    tilt_inertia: float = 0.0131  # [kg·m²] with the ball in the cradle
    pan_inertia: float = 0.0146  # [kg·m²]
    # gravity on the tilt axis: the carbon rod of Appendix D (the cradle's mass is not given;
    # Appendix H sets mcatcher = 0), the ball added while held
    rod_density: float = 0.0886  # [kg/m] rho_cf
    rod_length: float = 0.6985  # [m] l_arm
    rod_start: float = 0.00475  # [m] rod's near end from the axis (p_arm)
    # friction (Table 3), referred to the load
    tilt_coulomb: tuple[float, float] = (0.0156, 0.0294)  # [N·m] (positive, |negative|)
    tilt_viscous_line: float = 0.0436  # [N·m·s/rad] Table 3 average of the line fits
    tilt_viscous_exponent: float = 1.7  # [1] §5.1, Eq. 11
    tilt_fit_speeds: tuple[float, float] = (0.1, 12.0)  # [rad/s] Appendix E's min/max_ssw
    pan_coulomb: tuple[float, float] = (0.1653, 0.1847)  # [N·m] (positive, |negative|)
    pan_viscous: float = 0.0449  # [N·m·s/rad] Table 3 average (0.0504 / 0.0394 by direction)
    # the encoder (not in the report: 4096 counts per load revolution, as docs/juggler_example.py)
    encoder_counts: int = 4096

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if any(not math.isfinite(x) or x < 0.0 for x in values):
                raise ConfigError(f"juggler parameters: {f.name} must be finite and ≥ 0: {value}")
        if self.tilt_inertia <= self.ball_mass * self.throw_radius**2:
            raise ConfigError("juggler parameters: tilt_inertia must exceed the ball's m·r²")

    # ---- derived -------------------------------------------------------------------------

    def gain(self, gear: float) -> float:
        """Load torque per amplifier volt [N·m/V]: N · Nm · KT · KA (Table 2)."""
        return gear * self.internal_reduction * self.torque_constant * self.amplifier_gain

    @property
    def tilt_gain(self) -> float:
        """[N·m/V] 1.5 × 19.5 × 4.36e-2 × 0.1 = 0.12753 (the report prints 0.12573, a slip)."""
        return self.gain(self.tilt_gear)

    @property
    def pan_gain(self) -> float:
        """[N·m/V] 4 × 19.5 × 4.36e-2 × 0.1 = 0.34008."""
        return self.gain(self.pan_gear)

    def speed_torque(self, gear: float) -> TorqueSaturation:
        """The Fig. 12 line referred to a load behind the belt gear `gear`."""
        return TorqueSaturation(
            tau_max=self.gearbox_stall_torque * gear, v_max=self.gearbox_no_load_speed / gear
        )

    @property
    def cradle_radius(self) -> float:
        """[m] the catch tolerance: the ball's centre within the hoop (§4.7: ±0.0508 m)."""
        return self.cradle_diameter / 2.0

    @property
    def rod_mgl(self) -> float:
        """[N·m] the rod's gravity torque at horizontal: m·g·(distance of its centre)."""
        mass = self.rod_density * self.rod_length
        return mass * self.g * (self.rod_start + self.rod_length / 2.0)

    @property
    def ball_mgl(self) -> float:
        """[N·m] the held ball's gravity torque at horizontal."""
        return self.ball_mass * self.g * self.throw_radius

    @property
    def ball_inertia(self) -> float:
        """[kg·m²] the held ball about the tilt axis, m·r² (a point mass)."""
        return self.ball_mass * self.throw_radius**2

    @property
    def tilt_viscous_power(self) -> float:
        """[N·m·(s/rad)^1.7] b of the |v|^1.7 friction (see power_law_matching_line)."""
        low, high = self.tilt_fit_speeds
        return power_law_matching_line(
            self.tilt_viscous_line, low, high, self.tilt_viscous_exponent
        )

    @property
    def encoder_quantum(self) -> float:
        """[rad] one encoder count at the load."""
        return 2.0 * math.pi / self.encoder_counts


def tilt_model(p: RigParameters, *, with_ball: bool) -> AxisModel:
    """The tilt axis: asymmetric Coulomb, |v|^1.7 viscous, gravity, the speed-torque line.

    `with_ball`: the ball held in the cradle (Table 1's inertia) or thrown (its m·r² and weight
    removed).
    """
    inertia = p.tilt_inertia if with_ball else p.tilt_inertia - p.ball_inertia
    mgl = p.rod_mgl + (p.ball_mgl if with_ball else 0.0)
    effects: tuple[Effect, ...] = (
        CoulombAsymmetric(fc_pos=p.tilt_coulomb[0], fc_neg=p.tilt_coulomb[1]),
        ViscousPower(b=p.tilt_viscous_power, delta=p.tilt_viscous_exponent),
        Gravity(mgl=mgl, q0=0.0),
        p.speed_torque(p.tilt_gear),
    )
    name = "juggler-tilt" + ("" if with_ball else "-thrown")
    return AxisModel(name, "u", "q", inertia, p.tilt_gain, effects)


def pan_model(p: RigParameters) -> AxisModel:
    """The pan axis: asymmetric Coulomb, linear viscous, the speed-torque line; no gravity
    (a vertical axis; the report treats pan and tilt as decoupled, §3.1)."""
    effects: tuple[Effect, ...] = (
        CoulombAsymmetric(fc_pos=p.pan_coulomb[0], fc_neg=p.pan_coulomb[1]),
        Viscous(b=p.pan_viscous),
        p.speed_torque(p.pan_gear),
    )
    return AxisModel("juggler-pan", "u", "q", p.pan_inertia, p.pan_gain, effects)


_FRICTION_PARAMS = ("fc_pos", "fc_neg", "fc", "fs", "b")


def scale_model(model: AxisModel, *, friction: float = 1.0, inertia: float = 1.0) -> AxisModel:
    """A copy with every friction level and coefficient × `friction` and the inertia ×
    `inertia`: how the campaign makes the true rig differ from the model its controller has."""
    if not (friction > 0.0 and inertia > 0.0):
        raise ConfigError(f"scale_model: scales must be > 0, got {friction}, {inertia}")
    effects = []
    for effect in model.effects:
        if effect.is_friction:
            params = effect.params().items()
            changes = {k: v * friction for k, v in params if k in _FRICTION_PARAMS}
            effect = dataclasses.replace(effect, **changes)  # noqa: PLW2901 (the scaled copy)
        effects.append(effect)
    return model.replace(inertia=model.inertia * inertia, effects=tuple(effects))
