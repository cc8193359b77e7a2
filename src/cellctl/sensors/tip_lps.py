"""A simulated laser positioning system (LPS) on the tool tip: its position in the LPS frame S.

A retro-reflector at the tool tip T is tracked by the LPS head; each sample is the reflector's
position p_S at the sample's stamp, delivered `latency_s` later, with white noise per axis and
optionally the instrument's scale and bias error (repeatable, so a calibration could remove
them; the sensor-based servo does not need it to, since it compares the tip with the palette
seen by the same head). The palette's own pose comes from the same head
(`cellctl.sensors.lps.SimulatedLps`), sampled at the same instants.

Interface: `.spec`, `.period`, `.measure(stamp, p_S_true) -> TipSample`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from cellctl.errors import ConfigError
from cellctl.geometry import Array


class TipSample(NamedTuple):
    stamp: float  # [s] when the tip was measured (cell clock)
    available: float  # [s] when the sample reaches the controller (stamp + latency)
    p_S: Array  # (3,) [m] the measured tip position in the LPS frame


@dataclass(frozen=True)
class TipLpsSpec:
    """The instrument; defaults as `LpsSpec` (estimates for an LPS head, not a datasheet)."""

    rate_hz: float = 200.0  # [Hz] samples per second
    latency_s: float = 0.003  # [s] from the measurement to the sample at the controller
    noise_m: float = 0.03e-3  # [m] RMS of the 3-D position noise (per axis: / √3)
    scale_error: float = 0.0  # [-] length scale error of the instrument
    noise: bool = True  # False: exact positions (scale still applies)
    seed: int = 1

    def __post_init__(self) -> None:
        for name in ("rate_hz", "latency_s", "noise_m", "scale_error"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"TipLpsSpec.{name}: expected a number, got {value!r}")
            if not math.isfinite(value):
                raise ConfigError(f"TipLpsSpec.{name}: must be finite, got {value}")
        if self.rate_hz <= 0.0:
            raise ConfigError(f"TipLpsSpec.rate_hz: must be > 0 [Hz], got {self.rate_hz}")
        for name in ("latency_s", "noise_m"):
            if getattr(self, name) < 0.0:
                raise ConfigError(f"TipLpsSpec.{name}: must be ≥ 0, got {getattr(self, name)}")


class SimulatedTipLps:
    """Samples the true tip position the way the LPS would; repeatable for a given seed."""

    def __init__(self, spec: TipLpsSpec | None = None) -> None:
        self.spec = s = spec or TipLpsSpec()
        self.period = 1.0 / s.rate_hz  # [s]
        self._rng = np.random.default_rng(s.seed)
        self._sigma = s.noise_m / math.sqrt(3.0) if s.noise else 0.0  # [m] per axis

    def measure(self, stamp: float, p_S_true: ArrayLike) -> TipSample:
        """The sample of the true tip p_S (3,) [m] at `stamp` [s]."""
        p = (1.0 + self.spec.scale_error) * np.asarray(p_S_true, dtype=float)
        if p.shape != (3,):
            raise ValueError(f"p_S_true must be a point (3,) [m], got shape {p.shape}")
        if self._sigma > 0.0:
            p = p + self._rng.normal(scale=self._sigma, size=3)
        return TipSample(stamp, stamp + self.spec.latency_s, p)
