"""A simulated force sensor in the pen holder: the axial force on the pen.

A one-axis load cell between the tool flange and the pen's spring reads the force along the
pen's axis (the tool's approach z_T), compression positive. With the pen upright that is the
palette's normal push; tilted by γ it reads F_n·cos γ plus the friction's share along the axis
(both second order for the degree or so of tilt the servo allows). Each sample is stamped,
delivered `latency_s` later, with white noise and an optional constant bias (a load cell's
zero drifts; a tare before contact removes it).

Interface: `.spec`, `.period`, `.measure(stamp, F_B, z_B) -> ForceSample`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from cellctl.errors import ConfigError


class ForceSample(NamedTuple):
    stamp: float  # [s] when the force was measured
    available: float  # [s] when the sample reaches the controller
    axial: float  # [N] pen compression along the tool axis, ≥ 0 pushes the pen into its holder


@dataclass(frozen=True)
class ForceSensorSpec:
    """A small strain-gauge load cell; estimates."""

    rate_hz: float = 1000.0  # [Hz]
    latency_s: float = 0.001  # [s]
    noise_n: float = 0.01  # [N] RMS
    bias_n: float = 0.0  # [N]
    seed: int = 2

    def __post_init__(self) -> None:
        for name in ("rate_hz", "latency_s", "noise_n", "bias_n"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"ForceSensorSpec.{name}: expected a number, got {value!r}")
            if not math.isfinite(value):
                raise ConfigError(f"ForceSensorSpec.{name}: must be finite, got {value}")
        if self.rate_hz <= 0.0:
            raise ConfigError(f"ForceSensorSpec.rate_hz: must be > 0 [Hz], got {self.rate_hz}")
        for name in ("latency_s", "noise_n"):
            if getattr(self, name) < 0.0:
                raise ConfigError(f"ForceSensorSpec.{name}: must be ≥ 0, got {getattr(self, name)}")


class SimulatedForceSensor:
    """Samples the axial component of the force on the pen; repeatable for a given seed."""

    def __init__(self, spec: ForceSensorSpec | None = None) -> None:
        self.spec = s = spec or ForceSensorSpec()
        self.period = 1.0 / s.rate_hz  # [s]
        self._rng = np.random.default_rng(s.seed)

    def measure(self, stamp: float, F_B: ArrayLike, approach_B: ArrayLike) -> ForceSample:
        """The force on the pen F_B (3,) [N] and the pen's axis (tool z, pointing out of the
        tool towards the paper) approach_B (3,), both in any one frame."""
        F, z = np.asarray(F_B, dtype=float), np.asarray(approach_B, dtype=float)
        # The palette pushes the pen back against its approach: compression is −F·z.
        axial = -float(F @ z) + self.spec.bias_n
        if self.spec.noise_n > 0.0:
            axial += float(self._rng.normal(scale=self.spec.noise_n))
        return ForceSample(stamp, stamp + self.spec.latency_s, axial)
