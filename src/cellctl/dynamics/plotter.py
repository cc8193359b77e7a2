"""The XY plotter that carries the palette: two belt-driven axes and an optional rotation stage,
each a real axis with its own servo and friction, following the programmed motion X_WP(t).

Each axis (x, y [m]; θ [rad] about W's z) is an `AxisPlant` of an `AxisModel` (plant-model.md:
mass or inertia, Stribeck and viscous friction), driven by its own servo at the plant step
(1 kHz by default), whose drive limits the command to ±u_max:

    u = m̂·a_ref + b̂·v_ref + f̂c·sgn(v_ref) + kp·(q_ref − q_enc) + kd·(v_ref − v̂)
    kp = m̂·ω², kd = 2ζ·m̂·ω,  ω = 2π·bandwidth

where m̂, b̂, f̂c are the servo's *estimates* of the axis (deliberately not the truth), q_enc is
the encoder reading (quantized) and v̂ the low-passed encoder difference. The servo has no
integrator, so uncompensated friction shows as a small lag while moving and as a stick (a flat
spot) at every reversal: the real palette pose differs from the programmed one by tens of µm,
what the tracker has to catch.

The stage sits on the XY carriage with its axis through the palette origin P, so
X_WP = transform(rot_z(θ), (x, y, 0)), the same form as `PaletteMotion.X_WP`.

The default numbers are estimates for a small belt-driven XY table, not identified values; see
`belt_axis` and `rotation_stage_axis` for the reasoning behind each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from cellctl.dynamics.axis import AxisPlant, AxisState
from cellctl.effects import AxisModel, Stribeck, Viscous
from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.planning.palette_motion import PaletteMotion

AXES = ("x", "y", "theta")


class PoseProgram(Protocol):
    """Anything that programs the palette pose: X_WP(t) (4, 4) [m] at time t [s]."""

    def X_WP(self, t: float) -> Array: ...


@dataclass(frozen=True, kw_only=True)
class AxisServo:
    """The PD + feedforward servo of one axis, tuned on its own estimates of the axis.

    Units: [m], [N] for a linear axis; [rad], [N·m] for the rotation stage.
    """

    inertia: float  # [kg] or [kg·m²] the servo's estimate: acceleration feedforward, gains
    viscous: float = 0.0  # [N·s/m] or [N·m·s/rad] estimate: velocity feedforward b̂·v_ref
    coulomb: float = 0.0  # [N] or [N·m] friction feedforward f̂c·sgn(v_ref); 0: none
    bandwidth_hz: float = 15.0  # [Hz] natural frequency of the PD loop on the estimate
    damping: float = 0.8  # [-] damping ratio ζ of the PD loop
    encoder_step: float = 1e-6  # [m] or [rad] encoder quantum; 0: an ideal encoder
    velocity_cutoff_hz: float = 200.0  # [Hz] first-order low-pass on the encoder difference
    u_max: float = math.inf  # [N] or [N·m] the drive's command (current) limit, |u| ≤ u_max

    def __post_init__(self) -> None:
        positive = ("inertia", "bandwidth_hz", "damping", "velocity_cutoff_hz", "u_max")
        for name in (*positive, "viscous", "coulomb", "encoder_step"):
            value = getattr(self, name)
            finite = math.isfinite(value) or (name == "u_max" and value == math.inf)
            if not finite or value < 0.0 or (name in positive and value == 0.0):
                need = "> 0" if name in positive else "≥ 0"
                raise ConfigError(f"AxisServo.{name}: must be finite and {need}, got {value}")

    @property
    def kp(self) -> float:
        """[N/m] or [N·m/rad] position gain m̂·ω²."""
        return self.inertia * (2.0 * math.pi * self.bandwidth_hz) ** 2

    @property
    def kd(self) -> float:
        """[N·s/m] or [N·m·s/rad] velocity gain 2ζ·m̂·ω."""
        return 2.0 * self.damping * self.inertia * 2.0 * math.pi * self.bandwidth_hz


@dataclass(frozen=True, kw_only=True)
class PlotterAxis:
    """One axis: the true plant and the servo that drives it (input u in [N] or [N·m])."""

    model: AxisModel
    servo: AxisServo


def belt_axis(
    name: str,
    moving_mass: float,
    *,
    fc: float = 2.0,
    fs: float = 2.6,
    b: float = 4.0,
    belief: float = 0.9,
) -> PlotterAxis:
    """A belt-driven linear axis: input u is the belt force [N] (gain 1).

    Estimates, not identified values:
    - moving mass [kg]: palette (1.5 kg) + rotation stage (0.6 kg) + carriages, plus the motor
      rotor reflected through a 20-tooth GT2 pulley (J ≈ 5.4e-6 kg·m², r ≈ 6.4 mm: ≈ 0.13 kg);
    - friction of a linear guide and a belt: Stribeck with kinetic `fc` [N], breakaway `fs` [N],
      Stribeck speed 2 mm/s, and viscous `b` [N·s/m] (belt bending, motor damping);
    - a NEMA-17 class motor, ≈ 0.4 N·m on that pulley: the drive limits the command to 60 N.
      Its speed limit (≈ 2 m/s at 3000 rpm) is 40× the programs' speeds, so the model leaves out
      `torque_saturation`, whose per-step cost would be a fifth of the plotter's budget;
    - the servo believes `belief` of the true mass and viscous friction, half the Coulomb.
    """
    model = AxisModel(
        name=name,
        input="u",
        coordinate="q",
        inertia=moving_mass,
        gain=1.0,
        effects=(
            Stribeck(fc=fc, fs=fs, vs=0.002),
            Viscous(b=b),
        ),
    )
    servo = AxisServo(
        inertia=belief * moving_mass,
        viscous=belief * b,
        coulomb=0.5 * fc,
        encoder_step=1e-6,
        u_max=60.0,
    )
    return PlotterAxis(model=model, servo=servo)


def rotation_stage_axis(belief: float = 0.9) -> PlotterAxis:
    """The rotation stage under the palette: input u is the stage torque [N·m] (gain 1).

    Estimates: palette 0.30 × 0.20 m of 1.5 kg about its centre, 1.5·(0.3² + 0.2²)/12 ≈ 0.016,
    turntable ≈ 0.003 and the motor rotor through a 10:1 reduction ≈ 0.0005: 0.02 kg·m².
    Bearing and gear friction 0.03 N·m kinetic, 0.04 N·m breakaway, Stribeck speed 0.01 rad/s,
    viscous 0.02 N·m·s/rad; the drive limits the stage torque to 1.5 N·m. Encoder 1e-5 rad.
    """
    inertia, fc, b = 0.02, 0.03, 0.02
    model = AxisModel(
        name="theta",
        input="u",
        coordinate="q",
        inertia=inertia,
        gain=1.0,
        effects=(
            Stribeck(fc=fc, fs=0.04, vs=0.01),
            Viscous(b=b),
        ),
    )
    servo = AxisServo(
        inertia=belief * inertia,
        viscous=belief * b,
        coulomb=0.5 * fc,
        encoder_step=1e-5,
        u_max=1.5,
    )
    return PlotterAxis(model=model, servo=servo)


@dataclass(frozen=True, kw_only=True)
class PlotterConfig:
    """The plotter: its axes, whether the rotation stage is fitted, and the servo step."""

    x: PlotterAxis = field(default_factory=lambda: belt_axis("x", 3.5))  # carries the y axis
    y: PlotterAxis = field(default_factory=lambda: belt_axis("y", 2.5, fc=1.5, fs=2.0, b=3.0))
    theta: PlotterAxis = field(default_factory=rotation_stage_axis)
    rotation_stage: bool = True  # False: θ stays 0 and a programmed rotation is refused
    dt: float = 1e-3  # [s] servo and plant step (1 kHz)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ConfigError(f"PlotterConfig.dt: must be finite and > 0 [s], got {self.dt}")
        for name in AXES:
            axis = getattr(self, name)
            if not isinstance(axis, PlotterAxis):
                raise ConfigError(f"PlotterConfig.{name}: not a PlotterAxis: {axis!r}")

    @property
    def axes(self) -> tuple[PlotterAxis, ...]:
        """The axes that move: (x, y) or (x, y, θ)."""
        return (self.x, self.y, self.theta) if self.rotation_stage else (self.x, self.y)


class PlotterStep(NamedTuple):
    """The plotter at the end of one step."""

    t: float  # [s] time at the end of the step
    X_WP: Array  # (4, 4) [m] the palette's true pose in the plotter frame W
    X_WP_programmed: Array  # (4, 4) [m] the programmed pose at t
    error: tuple[float, float, float]  # [m, m, rad] programmed − true, per axis (θ 0 if no stage)
    command: tuple[float, float, float]  # [N, N, N·m] servo output u per axis over the step
    saturated: bool  # some axis's drive or actuator limited its command over the step


Reference = tuple[float, float, float, float, float, float, float, float, float]
"""(x, y, θ, vx, vy, ω, ax, ay, α) [m, rad, m/s, rad/s, m/s², rad/s²] of a programmed motion."""


class _PaletteReference:
    """PaletteMotion's X_WP with its exact derivatives, in plain floats (cheap at 1 kHz).

    Mirrors palette_motion.py term by term; tests hold it equal to `PaletteMotion.X_WP`.
    """

    def __init__(self, motion: PaletteMotion) -> None:
        self.kind, e = motion.kind, motion.extent
        self.e, self.w = e, (motion.speed / e if e else 0.0)
        self.ch, self.sh = math.cos(motion.heading), math.sin(motion.heading)
        self.turn_a = motion.turn_amplitude if motion.turn_rate else 0.0
        self.turn_w = motion.turn_rate / motion.turn_amplitude if motion.turn_rate else 0.0
        self.waves: list[list[tuple[float, float]]] = []
        if self.kind == "walk":  # palette_motion's draws, in its order
            rng = np.random.default_rng(motion.seed)
            freqs = rng.uniform(0.05, 0.3, size=(2, 3))
            phases = rng.uniform(0, 2 * math.pi, size=(2, 3))
            self.waves = [
                [(2.0 * math.pi * float(f), float(p)) for f, p in zip(fr, ph, strict=True)]
                for fr, ph in zip(freqs, phases, strict=True)
            ]

    @property
    def turns(self) -> bool:
        return self.turn_a != 0.0

    def restart(self, t: float) -> None:
        """Nothing to forget: the reference is a function of t alone."""

    def at(self, t: float) -> Reference:
        e, w = self.e, self.w
        if self.kind == "line":
            sn, cs = math.sin(w * t), math.cos(w * t)
            s, ds, dds = e * sn, e * w * cs, -e * w * w * sn
            x, vx, ax = s * self.ch, ds * self.ch, dds * self.ch
            y, vy, ay = s * self.sh, ds * self.sh, dds * self.sh
        elif self.kind == "arc":
            sn, cs = math.sin(w * t), math.cos(w * t)
            x, vx, ax = e * (cs - 1.0), -e * w * sn, -e * w * w * cs
            y, vy, ay = e * sn, e * w * cs, -e * w * w * sn
        elif self.kind == "walk":
            amp = e / 3.0
            xyz = []
            for waves in self.waves:
                p = v = a = 0.0
                for om, ph in waves:
                    sn, cs = math.sin(om * t + ph), math.cos(om * t + ph)
                    p, v, a = p + sn, v + om * cs, a - om * om * sn
                xyz.append((amp * p, amp * v, amp * a))
            (x, vx, ax), (y, vy, ay) = xyz
        else:  # still
            x = y = vx = vy = ax = ay = 0.0
        if self.turn_a:
            sn, cs = math.sin(self.turn_w * t), math.cos(self.turn_w * t)
            a, w = self.turn_a, self.turn_w
            th, om, al = a * sn, a * w * cs, -a * w * w * sn
        else:
            th = om = al = 0.0
        return (x, y, th, vx, vy, om, ax, ay, al)


class _SampledReference:
    """Any pose program, differentiated by central differences over one step h [s].

    Three X_WP calls per step: slower than `_PaletteReference`. Only x, y and the rotation
    about z are followed (the plotter cannot tilt or lift the palette)."""

    def __init__(self, program: PoseProgram, h: float) -> None:
        self.program, self.h = program, h
        self.turns = True
        self._theta = 0.0  # the last angle, for unwrapping

    def restart(self, t: float) -> None:
        """Unwrap the angle from the program's at t [s] again."""
        self._theta = self._xy_theta(t)[2]

    def _xy_theta(self, t: float) -> tuple[float, float, float]:
        X = self.program.X_WP(t)
        th = math.atan2(float(X[1, 0]), float(X[0, 0]))
        return float(X[0, 3]), float(X[1, 3]), th

    def at(self, t: float) -> Reference:
        h = self.h
        (x0, y0, t0), (x1, y1, t1), (x2, y2, t2) = (self._xy_theta(t + d) for d in (-h, 0.0, h))
        d01, d12 = _wrap(t1 - t0), _wrap(t2 - t1)
        self._theta = th = self._theta + _wrap(t1 - self._theta)
        return (
            x1,
            y1,
            th,
            (x2 - x0) / (2 * h),
            (y2 - y0) / (2 * h),
            (d01 + d12) / (2 * h),
            (x2 - 2 * x1 + x0) / (h * h),
            (y2 - 2 * y1 + y0) / (h * h),
            (d12 - d01) / (h * h),
        )


def _wrap(angle: float) -> float:
    """`angle` [rad] wrapped into [−π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


_EYE = np.eye(4)


def _pose(x: float, y: float, th: float) -> Array:
    """(4, 4) transform(rot_z(th), (x, y, 0)), filled into a copy of I (half the cost)."""
    c, s = math.cos(th), math.sin(th)
    X = _EYE.copy()
    X[0, 0], X[0, 1], X[0, 3] = c, -s, x
    X[1, 0], X[1, 1], X[1, 3] = s, c, y
    return X


class _ServoState:
    """Per-run state of one axis's servo: encoder reading and the filtered velocity."""

    __slots__ = ("alpha", "dt", "enc", "kd", "kp", "quantum", "servo", "v_hat")

    def __init__(self, servo: AxisServo, dt: float, q0: float, v0: float) -> None:
        self.servo, self.dt = servo, dt
        self.kp, self.kd = servo.kp, servo.kd
        self.quantum = servo.encoder_step
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * servo.velocity_cutoff_hz * dt)
        self.enc = self.read(q0 - v0 * dt)  # as if it had been moving at v0 before
        self.v_hat = v0

    def read(self, q: float) -> float:
        """The encoder reading of position q."""
        n = self.quantum
        return round(q / n) * n if n else q

    def command(self, q: float, q_ref: float, v_ref: float, a_ref: float) -> float:
        """The servo output u for the axis at q (true) and the reference at the same instant."""
        s = self.servo
        enc = self.read(q)
        self.v_hat += self.alpha * ((enc - self.enc) / self.dt - self.v_hat)
        self.enc = enc
        ff = s.inertia * a_ref + s.viscous * v_ref
        if s.coulomb and v_ref:
            ff += s.coulomb if v_ref > 0.0 else -s.coulomb
        u = ff + self.kp * (q_ref - enc) + self.kd * (v_ref - self.v_hat)
        return max(-s.u_max, min(s.u_max, u))


class PlotterPlant:
    """The plotter following a program: `step()` advances one `config.dt`.

    `program` is a `PaletteMotion` (exact derivatives, cheap) or any object with X_WP(t)
    (differentiated numerically). The axes start on the program at `t0` [s], at its position
    and velocity (a running start: no start-up transient). Without the rotation stage a
    PaletteMotion that turns is refused (another program's rotation is not followed: θ stays 0).
    """

    def __init__(
        self,
        program: PaletteMotion | PoseProgram,
        config: PlotterConfig | None = None,
        *,
        t0: float = 0.0,
    ) -> None:
        self.config = c = config if config is not None else PlotterConfig()
        self.program = program
        ref: _PaletteReference | _SampledReference
        if isinstance(program, PaletteMotion):
            ref = _PaletteReference(program)
        elif callable(getattr(program, "X_WP", None)):
            ref = _SampledReference(program, c.dt)
        else:
            raise ConfigError(f"PlotterPlant: program {program!r} has no X_WP(t)")
        if ref.turns and isinstance(program, PaletteMotion) and not c.rotation_stage:
            raise ConfigError(
                f"PlotterPlant: the motion turns (turn_rate {program.turn_rate} rad/s) but the "
                "plotter has no rotation stage; set PlotterConfig.rotation_stage or turn_rate 0"
            )
        self._ref = ref
        self._n = len(c.axes)
        self._plants = [AxisPlant(a.model, c.dt) for a in c.axes]
        # Saturation shows as |τ_act| < |gain·u|; with a deadzone the command goes through it.
        self._check_sat = [bool(a.model.saturations) for a in c.axes]
        self._deadzone = [bool(a.model.deadzones) for a in c.axes]
        self._servos: list[_ServoState] = []
        self._t0, self._k = 0.0, 0
        self._now: Reference = ref.at(t0)
        self.reset(t0)

    def set_program(self, program: PoseProgram) -> None:
        """Follow `program` from now on, the axes where they are (a `SwitchedMotion` blends
        from the old program, so the reference stays continuous)."""
        self.program = program
        self._ref = _SampledReference(program, self.config.dt)
        self._ref.restart(self.t)
        self._now = self._ref.at(self.t)

    @property
    def t(self) -> float:
        """[s] the plotter's time now."""
        return self._t0 + self._k * self.config.dt

    @property
    def states(self) -> tuple[AxisState, ...]:
        """The axes (x, y[, θ]) after the last step."""
        return tuple(p.state for p in self._plants)

    def reset(self, t0: float = 0.0) -> None:
        """Put the axes on the program at time t0 [s], at its position and velocity."""
        self._t0, self._k = float(t0), 0
        self._ref.restart(self._t0)
        r = self._now = self._ref.at(self._t0)
        self._servos = []
        for i, (plant, axis) in enumerate(zip(self._plants, self.config.axes, strict=True)):
            plant.reset(r[i], r[3 + i])
            self._servos.append(_ServoState(axis.servo, self.config.dt, r[i], r[3 + i]))

    def X_WP(self) -> Array:
        """(4, 4) [m] the palette's true pose now."""
        s = [p.state.q for p in self._plants]
        return _pose(s[0], s[1], s[2] if self._n == 3 else 0.0)

    def step(self) -> PlotterStep:
        """Servo every axis on the program at the current time, then advance one dt."""
        r, n = self._now, self._n
        u = [0.0, 0.0, 0.0]
        q = [0.0, 0.0, 0.0]
        saturated = False
        for i in range(n):
            plant = self._plants[i]
            servo = self._servos[i]
            u[i] = ui = servo.command(plant.state.q, r[i], r[3 + i], r[6 + i])
            saturated = saturated or abs(ui) == servo.servo.u_max
            s = plant.step(ui)
            q[i] = s.q
            if self._check_sat[i]:
                m = plant.model
                cmd = m.gain * (float(m.input_transform(ui)) if self._deadzone[i] else ui)
                saturated = saturated or abs(s.tau_act) < abs(cmd) * (1.0 - 1e-12)
        self._k += 1
        t = self.t
        r = self._now = self._ref.at(t)
        return PlotterStep(
            t,
            _pose(q[0], q[1], q[2]),
            _pose(r[0], r[1], r[2] if n == 3 else 0.0),
            (r[0] - q[0], r[1] - q[1], (r[2] - q[2]) if n == 3 else 0.0),
            (u[0], u[1], u[2]),
            saturated,
        )
