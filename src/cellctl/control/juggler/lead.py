"""Lead compensators for the juggler's axes: continuous design, discretization, stability margins.

The report's tilt controller (§4.6, Appendix H) is C(s) = 80·(0.41 s + 1)/(0.064 s + 1) [N·m/rad]
on the linearized plant G(s) = 1/(J s² + Bv s) (Eq. 12 at θ_d = π/2, where the gravity term
m·g·l·cos θ_d vanishes) with J = 0.0131 kg·m², Bv = 0.0204 N·m·s/rad (the controller design's
viscous value; Table 1 says 0.0436 — shared/seeds/README.md notes the two). Discretized by
zero-order hold at 1 ms (MATLAB's c2d default) it is the report's
C(z) = 80·(6.406 z − 6.391)/(z − 0.9845).

Margins are those of the open loop L = C·G. For the discrete loop G is the ZOH-sampled plant and,
optionally, one sample of computation delay; frequencies up to Nyquist.

    python -m cellctl.control.juggler.lead [--gain K --zero T1 --pole T2 --dt S --delay N]
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy import signal

from cellctl.geometry import Array

REPORT_J = 0.0131  # [kg·m²] Appendix H
REPORT_BV = 0.0204  # [N·m·s/rad] Appendix H


@dataclass(frozen=True)
class Lead:
    """C(s) = gain·(zero·s + 1)/(pole·s + 1): gain [N·m/rad], time constants [s]."""

    gain: float = 80.0
    zero: float = 0.41
    pole: float = 0.064

    @property
    def num(self) -> Array:
        return self.gain * np.array([self.zero, 1.0])

    @property
    def den(self) -> Array:
        return np.array([self.pole, 1.0])

    def discrete(self, dt: float) -> DiscreteFilter:
        """The zero-order-hold discretization at dt [s] (scipy cont2discrete)."""
        num, den, _ = signal.cont2discrete((self.num, self.den), dt, method="zoh")
        return DiscreteFilter(np.ravel(num), np.ravel(den))


class DiscreteFilter:
    """y = (b0 + b1 z⁻¹)/(1 + a1 z⁻¹) · x, a first-order section stepped once per sample."""

    def __init__(self, b: Array, a: Array) -> None:
        b, a = np.asarray(b, dtype=float) / a[0], np.asarray(a, dtype=float) / a[0]
        if len(b) != 2 or len(a) != 2:
            raise ValueError(f"DiscreteFilter: a first-order section, got b {b}, a {a}")
        self.b0, self.b1, self.a1 = float(b[0]), float(b[1]), float(a[1])
        self._x = 0.0
        self._y = 0.0

    def reset(self, x: float = 0.0) -> None:
        """Start at the steady state for a constant input x."""
        self._x = x
        self._y = x * (self.b0 + self.b1) / (1.0 + self.a1)

    def step(self, x: float) -> float:
        y = self.b0 * x + self.b1 * self._x - self.a1 * self._y
        self._x, self._y = x, y
        return y


class Margins(NamedTuple):
    gain_margin_db: float  # [dB] at the phase crossover (inf: the phase never reaches −180°)
    phase_margin_deg: float  # [°] at the gain crossover
    phase_crossover: float  # [rad/s] (nan if none)
    gain_crossover: float  # [rad/s] (nan if none)


def plant(j: float = REPORT_J, bv: float = REPORT_BV) -> tuple[Array, Array]:
    """G(s) = 1/(J s² + Bv s): torque [N·m] to angle [rad]."""
    return np.array([1.0]), np.array([j, bv, 0.0])


def _margins(w: Array, loop: Array) -> Margins:
    mag = np.abs(loop)
    phase = np.unwrap(np.angle(loop))
    gm, wpc = math.inf, math.nan
    # phase crossovers of −180° (mod 360°): the first one, where stability is lost first
    shifted = (phase + np.pi) / (2 * np.pi)
    turns = np.floor(shifted)
    idx = np.flatnonzero(np.diff(turns) != 0)
    if len(idx):
        i = int(idx[0])
        wpc = float(w[i])
        gm = float(-20.0 * np.log10(mag[i]))
    pm, wgc = math.inf, math.nan
    idx = np.flatnonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))
    if len(idx):
        i = int(idx[-1])
        wgc = float(w[i])
        pm = float(math.degrees(math.remainder(phase[i] + math.pi, 2 * math.pi)))
    return Margins(gm, pm, wpc, wgc)


def continuous_margins(c: Lead, g: tuple[Array, Array] | None = None) -> Margins:
    """Margins of C(s)·G(s) on a log grid 1e-2 … 1e5 rad/s."""
    num, den = g or plant()
    w = np.logspace(-2, 5, 200_000)
    s = 1j * w
    loop = np.polyval(c.num, s) / np.polyval(c.den, s) * np.polyval(num, s) / np.polyval(den, s)
    return _margins(w, loop)


def discrete_margins(
    c: Lead, dt: float, g: tuple[Array, Array] | None = None, *, delay: int = 0
) -> Margins:
    """Margins of C(z)·G_zoh(z)·z^−delay up to the Nyquist frequency π/dt."""
    num, den = g or plant()
    gd_num, gd_den, _ = signal.cont2discrete((num, den), dt, method="zoh")
    cd = c.discrete(dt)
    w = np.logspace(-2, math.log10(math.pi / dt), 200_000)[:-1]
    z = np.exp(1j * w * dt)
    cz = (cd.b0 * z + cd.b1) / (z + cd.a1)
    gz = np.polyval(np.ravel(gd_num), z) / np.polyval(np.ravel(gd_den), z)
    return _margins(w, cz * gz * z**-delay)


def describe(c: Lead, dt: float, g: tuple[Array, Array] | None = None) -> str:
    """The design, its discretization and margins as text."""
    cd = c.discrete(dt)
    lines = [
        f"C(s) = {c.gain:g}·({c.zero:g} s + 1)/({c.pole:g} s + 1)  [N·m/rad]",
        f"C(z) = {c.gain:g}·({cd.b0 / c.gain:.4f} z {cd.b1 / c.gain:+.4f})/(z {cd.a1:+.4f})"
        f"  (zoh, dt = {dt:g} s)",
    ]
    for label, m in (
        ("continuous", continuous_margins(c, g)),
        ("discrete", discrete_margins(c, dt, g)),
        ("discrete + 1 sample delay", discrete_margins(c, dt, g, delay=1)),
    ):
        gain = _margin("gain", m.gain_margin_db, " dB", m.phase_crossover, "phase never −180°")
        phase = _margin("phase", m.phase_margin_deg, "°", m.gain_crossover, "gain never 1")
        lines.append(f"{label:>26}: {gain}, {phase}")
    return "\n".join(lines)


def _margin(name: str, value: float, unit: str, crossover: float, none: str) -> str:
    """A margin at its crossover, or why there is none (an infinite margin has no frequency)."""
    if math.isfinite(crossover):
        return f"{name} margin {value:.2f}{unit} at {crossover:.1f} rad/s"
    return f"{name} margin {value:.2f}{unit} ({none})"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cellctl.control.juggler.lead")
    parser.add_argument("--gain", type=float, default=80.0, help="[N·m/rad]")
    parser.add_argument("--zero", type=float, default=0.41, help="[s]")
    parser.add_argument("--pole", type=float, default=0.064, help="[s]")
    parser.add_argument("--dt", type=float, default=1e-3, help="[s]")
    parser.add_argument("--inertia", type=float, default=REPORT_J, help="[kg·m²]")
    parser.add_argument("--viscous", type=float, default=REPORT_BV, help="[N·m·s/rad]")
    args = parser.parse_args(argv)
    print(
        describe(Lead(args.gain, args.zero, args.pole), args.dt, plant(args.inertia, args.viscous))
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
