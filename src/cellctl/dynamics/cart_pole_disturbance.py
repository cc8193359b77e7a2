"""Disturbances the cart-pole model otherwise lacks: a band-limited random force on the cart and a
band-limited random torque on the pendulum. OFF by default (every rms 0): issue 8's figures are
the undisturbed model's, as the thesis defines them.

Why they are wanted: without them the simulated rig comes to rest inside its stiction bands (the
pendulum's 0.003 N·m Coulomb holds it within ±3.6 mrad of upright, the cart's 2–3.7 N holds the
cart), so the encoder-reading MSE the thesis compares is 0 or one count². The real rig chattered
(figure 10.3) and its cart wandered by about 5 cm (MSE_c 2–4e-3 m²). The thesis names what the
model leaves out, without measuring it: friction that changes along the belt and from test to
test, its teeth, vibration.

Each term is a first-order Gauss–Markov process (white noise through a first-order low-pass of
corner `bandwidth`), stationary with the given rms:

    d[k+1] = a·d[k] + rms·√(1 − a²)·w[k],   a = exp(−2π·bandwidth·dt),   w ~ N(0, 1)

The magnitudes are ASSUMPTIONS, scaled on what the thesis gives (docs/pendulum.md, "Disturbed"):
- cart force: the friction the feedforward cancels is uncertain by about 1 N — the tuned
  3.3 N / 2.8 N against the appendix B.3 fits at mid-rail, 1.9 N right and 2.5 N left — and the
  fits change by 0.18 N over the 5 cm the cart wanders; the belt's tooth meshing and motor
  cogging put ripple of that order on top. Levels of 0.5–2 N rms are studied; bandwidth 5 Hz
  (the cart hardly moves, so the position-periodic ripple is slow; a choice).
- pendulum torque: air alone is negligible (a 0.2 m/s draft across the rod and mass, about
  3.7e-3 m² at 0.3 m, gives 3e-5 N·m); vibration of the frame through the bearing is not
  measured. Levels up to the bearing's own Coulomb 3 mN·m are studied; bandwidth 2 Hz.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from cellctl.errors import ConfigError

_BLOCK = 4096  # normals drawn at a time


@dataclass(frozen=True, kw_only=True)
class CartPoleDisturbance:
    """The disturbance model's parameters; every rms 0 (the default) is no disturbance."""

    cart_force_rms: float = 0.0  # [N] on the cart, along the rail
    cart_force_bandwidth: float = 5.0  # [Hz] first-order corner
    pendulum_torque_rms: float = 0.0  # [N·m] about the pivot
    pendulum_torque_bandwidth: float = 2.0  # [Hz]
    seed: int = 0  # the random stream; each trial of a campaign draws its own from it

    def __post_init__(self) -> None:
        for name in ("cart_force_rms", "pendulum_torque_rms"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"disturbance: {name} must be a finite number ≥ 0, got {value!r}")
        for name in ("cart_force_bandwidth", "pendulum_torque_bandwidth"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f"disturbance: {name} must be > 0 [Hz], got {value!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"disturbance: seed must be a whole number ≥ 0, got {self.seed!r}")

    @property
    def active(self) -> bool:
        return self.cart_force_rms > 0.0 or self.pendulum_torque_rms > 0.0

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> CartPoleDisturbance:
        """From a file's table; ConfigError naming `where`, the key and the valid keys."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a table, got {type(data).__name__}")
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise ConfigError(
                f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(allowed)}"
            )
        try:
            return cls(**data)
        except ConfigError as error:
            raise ConfigError(f"{where}: {error}") from None

    def describe(self) -> str:
        """One line for tables and titles."""
        if not self.active:
            return "no disturbance"
        return (
            f"cart {self.cart_force_rms:g} N rms ({self.cart_force_bandwidth:g} Hz), "
            f"pendulum {self.pendulum_torque_rms * 1e3:g} mN·m rms "
            f"({self.pendulum_torque_bandwidth:g} Hz)"
        )


class DisturbanceProcess:
    """The model's two processes at the plant's step `dt` [s]; `stream` picks an independent
    random stream of the spec's seed (a campaign gives each trial its own)."""

    def __init__(self, spec: CartPoleDisturbance, dt: float, *, stream: int = 0) -> None:
        self.spec = spec
        self._rng = np.random.default_rng((spec.seed, stream))
        self._a = (
            math.exp(-2.0 * math.pi * spec.cart_force_bandwidth * dt),
            math.exp(-2.0 * math.pi * spec.pendulum_torque_bandwidth * dt),
        )
        self._rms = (spec.cart_force_rms, spec.pendulum_torque_rms)
        self._gain = tuple(
            r * math.sqrt(1.0 - a * a) for r, a in zip(self._rms, self._a, strict=True)
        )
        self._normals = np.empty((0, 2))
        self._i = 0
        w = self._draw()
        self.value = (self._rms[0] * w[0], self._rms[1] * w[1])  # started stationary

    def _draw(self) -> tuple[float, float]:
        if self._i >= len(self._normals):
            self._normals = self._rng.standard_normal((_BLOCK, 2))
            self._i = 0
        w = self._normals[self._i]
        self._i += 1
        return float(w[0]), float(w[1])

    def step(self) -> tuple[float, float]:
        """(cart force [N], pendulum torque [N·m]) for the next plant step."""
        w = self._draw()
        (a0, a1), (g0, g1) = self._a, self._gain
        self.value = (a0 * self.value[0] + g0 * w[0], a1 * self.value[1] + g1 * w[1])
        return self.value
