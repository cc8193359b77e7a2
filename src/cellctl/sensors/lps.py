"""A simulated laser positioning system (LPS): the receiver R's pose in the LPS frame S, from
three retro-reflectors on the palette.

The LPS measures points, not poses. It finds each reflector (known positions p_R in the
receiver frame, the receiver being rigid on the palette) and reports its position in S with a
small noise; the pose X_SR is the rigid fit (Kabsch) of the three measured points to their p_R.
Against the magnetic tracker (`cellctl.sensors.tracker`) it is optically exact: no field
distortion, so nothing position-dependent beyond an optional scale and bias error of the
instrument (a calibration can remove those); the noise is per point, so the pose's orientation
noise shrinks with the reflectors' spread.

An optical system loses its line of sight: a hand, the robot's arm or the pen passing between
the head and a reflector. With `dropout_fraction > 0` some samples are lost, in bursts of mean
length `dropout_mean_samples` (a two-state Markov chain per sample: seen ⇄ occluded). A lost
sample is no sample: `measure` returns None. The receiver pose needs all three reflectors, so a
single occluded reflector loses the sample.

Interface as `SimulatedTracker`: `.spec` (with `rate_hz`, `latency_s`), `.period` and
`.measure(stamp, X_SR_true) -> TrackerSample | None`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from cellctl.errors import ConfigError
from cellctl.geometry import Array, transform
from cellctl.sensors.tracker import TrackerSample

_R = 0.08  # [m] radius of the default reflector triangle
DEFAULT_REFLECTORS_R: tuple[tuple[float, float, float], ...] = tuple(
    (_R * math.cos(a), _R * math.sin(a), 0.0) for a in (0.0, 2 * math.pi / 3, 4 * math.pi / 3)
)
"""[m] three reflectors at 120° on a circle of 80 mm about R's origin, in R's xy plane."""


@dataclass(frozen=True)
class LpsSpec:
    """The instrument. Rates and noise are estimates for a laser tracker/LPS head streaming a
    few targets, not a datasheet."""

    rate_hz: float = 100.0  # [Hz] poses per second (all three reflectors per sample)
    latency_s: float = 0.003  # [s] from the measurement to the sample on the bus
    noise_point_m: float = 0.03e-3  # [m] RMS of each reflector's 3-D position noise
    scale_error: float = 0.0  # [-] length scale error of the instrument, e.g. 50e-6 (50 ppm)
    bias_S: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m] constant offset of every point
    reflectors_R: tuple[tuple[float, float, float], ...] = DEFAULT_REFLECTORS_R  # [m] (3, 3)
    dropout_fraction: float = 0.0  # [-] long-run share of samples lost to occlusion, [0, 1)
    dropout_mean_samples: float = 5.0  # [samples] mean length of an occlusion, ≥ 1
    noise: bool = True  # False: points exact (scale and bias still apply)
    seed: int = 0

    def __post_init__(self) -> None:
        where = "LpsSpec"
        # Sequences from a file arrive as lists: keep them as (hashable) tuples.
        object.__setattr__(self, "bias_S", _floats(where, "bias_S", self.bias_S))
        points = self.reflectors_R
        if not isinstance(points, list | tuple):
            raise ConfigError(f"{where}.reflectors_R: must be three points (3, 3) [m]")
        object.__setattr__(
            self, "reflectors_R", tuple(_floats(where, "reflectors_R", p) for p in points)
        )
        for name in ("rate_hz", "latency_s", "noise_point_m", "scale_error"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ConfigError(f"{where}.{name}: must be finite, got {value}")
        if self.rate_hz <= 0.0:
            raise ConfigError(f"{where}.rate_hz: must be > 0 [Hz], got {self.rate_hz}")
        for name in ("latency_s", "noise_point_m"):
            if getattr(self, name) < 0.0:
                raise ConfigError(f"{where}.{name}: must be ≥ 0, got {getattr(self, name)}")
        if not 0.0 <= self.dropout_fraction < 1.0:
            raise ConfigError(
                f"{where}.dropout_fraction: must be in [0, 1), got {self.dropout_fraction}"
            )
        if not self.dropout_mean_samples >= 1.0:
            raise ConfigError(
                f"{where}.dropout_mean_samples: must be ≥ 1, got {self.dropout_mean_samples}"
            )
        bias = np.asarray(self.bias_S, dtype=float)
        if bias.shape != (3,) or not np.all(np.isfinite(bias)):
            raise ConfigError(f"{where}.bias_S: must be 3 finite numbers [m], got {self.bias_S}")
        p = np.asarray(self.reflectors_R, dtype=float)
        if p.shape != (3, 3) or not np.all(np.isfinite(p)):
            raise ConfigError(
                f"{where}.reflectors_R: must be three points (3, 3) [m], got {self.reflectors_R}"
            )
        spread = np.linalg.norm(np.cross(p[1] - p[0], p[2] - p[0]))  # twice the triangle's area
        if spread < 1e-6:  # [m²] collinear points fix no rotation about their line
            raise ConfigError(
                f"{where}.reflectors_R: the three reflectors are (nearly) collinear; "
                "they must span a triangle to fix the orientation"
            )


def _floats(where: str, name: str, value: object) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        raise ConfigError(f"{where}.{name}: must be a list of numbers [m], got {value!r}")
    return tuple(float(v) for v in value)


def kabsch(a: ArrayLike, b: ArrayLike) -> tuple[Array, Array]:
    """R (3, 3), t (3,) minimising Σ|R·a_i + t − b_i|² over points a, b (N, 3), N ≥ 3.

    A proper rotation (det R = +1), also for planar point sets."""
    pa, pb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ca, cb = pa.mean(axis=0), pb.mean(axis=0)
    u, _, vt = np.linalg.svd((pa - ca).T @ (pb - cb))
    d = 1.0 if np.linalg.det(vt.T @ u.T) >= 0.0 else -1.0
    R = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return R, cb - R @ ca


class SimulatedLps:
    """Samples the true X_SR(t) the way the LPS would; `measure` returns None for a lost sample.

    Draws are made in the order of the calls, so a run is repeatable for a given seed."""

    def __init__(self, spec: LpsSpec | None = None) -> None:
        self.spec = s = spec or LpsSpec()
        self.period = 1.0 / s.rate_hz  # [s]
        self.reflectors_R: Array = np.array(s.reflectors_R, dtype=float)  # (3, 3) [m]
        self.reflectors_R.setflags(write=False)
        self._bias = np.array(s.bias_S, dtype=float)
        self._rng = np.random.default_rng(s.seed)
        # Seen → occluded with p_lose, occluded → seen with p_back = 1/mean length; the chain
        # spends p_lose / (p_lose + p_back) = dropout_fraction of the samples occluded.
        f, n = s.dropout_fraction, s.dropout_mean_samples
        self._p_back = 1.0 / n
        self._p_lose = f / (n * (1.0 - f)) if f > 0.0 else 0.0
        self._occluded = False
        self.lost = 0  # samples lost so far

    def points_S(self, X_SR_true: ArrayLike) -> Array:
        """(3, 3) [m] the reflectors as measured (scale, bias, noise) for the true pose."""
        X = np.asarray(X_SR_true, dtype=float)
        p: Array = self.reflectors_R @ X[:3, :3].T + X[:3, 3]
        p = (1.0 + self.spec.scale_error) * p + self._bias
        if self.spec.noise and self.spec.noise_point_m > 0.0:
            p = p + self._rng.normal(scale=self.spec.noise_point_m / math.sqrt(3), size=(3, 3))
        return p

    def visible(self) -> bool:
        """Advance the occlusion chain by one sample; whether the reflectors are in sight."""
        if self._p_lose == 0.0 and not self._occluded:
            return True
        u = float(self._rng.random())
        self._occluded = u >= self._p_back if self._occluded else u < self._p_lose
        return not self._occluded

    def measure(self, stamp: float, X_SR_true: ArrayLike) -> TrackerSample | None:
        """The sample the LPS reports for the true pose at `stamp` [s], or None when the line of
        sight to a reflector is lost at that sample."""
        if not self.visible():
            self.lost += 1
            return None
        R, t = kabsch(self.reflectors_R, self.points_S(X_SR_true))
        return TrackerSample(stamp, stamp + self.spec.latency_s, transform(R, t))
