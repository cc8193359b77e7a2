"""A simulated magnetic tracker (Polhemus Fastrak-like): receiver R's pose in the source frame S.

It errs the way the device does (design.md): a sample every 1/120 s, available about 4 ms after
it was taken; a small jitter (0.15 mm, 0.025° RMS); and on top a smooth, repeatable distortion
of the field that depends on where the receiver is (0.76 mm, 0.15° RMS over the working volume,
the spec's static accuracy). A calibration can remove what is repeatable; no filter can. With
`distortion=False` only the jitter remains; with `jitter=False` too, it is an ideal tracker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from cellctl.geometry import Array, so3_exp, transform


class TrackerSample(NamedTuple):
    stamp: float  # [s] when the field was sampled (cell clock)
    available: float  # [s] when the sample reaches the bus (stamp + latency)
    X_SR: Array  # (4, 4) [m] the measured receiver pose


@dataclass(frozen=True)
class TrackerSpec:
    rate_hz: float = 120.0  # [Hz] one receiver
    latency_s: float = 0.004  # [s]
    jitter_position_m: float = 0.15e-3  # [m] RMS of the 3-D position noise
    jitter_angle_rad: float = math.radians(0.025)  # [rad] RMS of the orientation noise angle
    distortion_position_m: float = 0.76e-3  # [m] RMS over the working volume
    distortion_angle_rad: float = math.radians(0.15)  # [rad] RMS over the working volume
    volume_center_S: tuple[float, float, float] = (0.4, 0.0, 0.0)  # [m] working volume in S
    volume_half_size: tuple[float, float, float] = (0.25, 0.25, 0.15)  # [m]
    distortion: bool = True
    jitter: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        """ValueError naming the field: a bad value would otherwise surface as numpy's error
        from inside the running tracker."""
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed {self.seed!r}: must be an integer ≥ 0")
        if not self.rate_hz > 0.0:
            raise ValueError(f"rate_hz {self.rate_hz!r}: must be > 0")
        for name in (
            "latency_s",
            "jitter_position_m",
            "jitter_angle_rad",
            "distortion_position_m",
            "distortion_angle_rad",
        ):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} {getattr(self, name)!r}: must be ≥ 0")
        if not all(h > 0.0 for h in self.volume_half_size):
            raise ValueError(f"volume_half_size {self.volume_half_size!r}: must be > 0 each")


class DistortionField:
    """A smooth, repeatable field over space: a sum of long-wavelength plane waves, scaled so
    that its RMS over the working volume is the requested value."""

    WAVES = 6

    def __init__(self, spec: TrackerSpec, rms: float, rng: np.random.Generator) -> None:
        # Wavelengths of 0.4–1.5 m: smooth over a palette, varied over the volume.
        directions = rng.normal(size=(self.WAVES, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        wavelengths = rng.uniform(0.4, 1.5, size=self.WAVES)
        self.k = directions * (2 * math.pi / wavelengths)[:, None]  # (W, 3) [rad/m]
        self.phase = rng.uniform(0, 2 * math.pi, size=self.WAVES)
        self.amplitude = rng.normal(size=(self.WAVES, 3))  # (W, 3) direction of each wave's push
        c, h = np.array(spec.volume_center_S), np.array(spec.volume_half_size)
        probe = c + h * rng.uniform(-1, 1, size=(4000, 3))
        scale = float(np.sqrt(np.mean(np.sum(self._raw(probe) ** 2, axis=1))))
        self.amplitude *= rms / scale if scale > 0 else 0.0

    def _raw(self, p: Array) -> Array:
        return np.sin(p @ self.k.T + self.phase) @ self.amplitude

    def at(self, p_S: Array) -> Array:
        """The field (3,) at a point, or (N, 3) at points (N, 3)."""
        return self._raw(np.atleast_2d(p_S)).reshape(np.shape(p_S))


class SimulatedTracker:
    """Samples the true X_SR(t) the way the device would."""

    def __init__(self, spec: TrackerSpec | None = None) -> None:
        self.spec = s = spec or TrackerSpec()
        rng = np.random.default_rng(s.seed)
        self.position_field = DistortionField(s, s.distortion_position_m, rng)
        self.angle_field = DistortionField(s, s.distortion_angle_rad, rng)
        self._noise = np.random.default_rng(s.seed + 1)
        self.period = 1.0 / s.rate_hz

    def static_error(self, p_S: Array) -> tuple[Array, Array]:
        """The repeatable part at a receiver position: (position error [m], rotation vector)."""
        if not self.spec.distortion:
            return np.zeros(3), np.zeros(3)
        return self.position_field.at(p_S), self.angle_field.at(p_S)

    def measure(self, stamp: float, X_SR_true: Array) -> TrackerSample:
        """The sample the device reports for the true pose at `stamp` [s]."""
        s = self.spec
        p, R = X_SR_true[:3, 3], X_SR_true[:3, :3]
        dp, dw = self.static_error(p)
        if s.jitter:
            dp = dp + self._noise.normal(scale=s.jitter_position_m / math.sqrt(3), size=3)
            dw = dw + self._noise.normal(scale=s.jitter_angle_rad / math.sqrt(3), size=3)
        return TrackerSample(stamp, stamp + s.latency_s, transform(R @ so3_exp(dw), p + dp))
