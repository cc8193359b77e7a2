"""A simulated ball tracker: a cheap camera that reports the ball's centre, late and noisy.

It errs the way a hobby vision system does (the juggler report's §7 recommendation, "a sensor
on the ball"). The defaults, and why they are realistic for a cheap camera:

- `rate_hz` 120: a global-shutter USB camera (OV9281-class, 120 fps at 1280×800) or a PS3 Eye
  (125 fps at 320×240); 100–200 Hz is what such cameras give.
- `latency_s` 0.015: exposure (~1 ms), USB transfer of a frame (~5 ms), blob detection on a
  small computer (~5 ms) and the hand-over to the controller: 10–20 ms from exposure to use.
- `noise_m` 0.003 per axis: 2 m from the rig a 640-pixel-wide view spans ~2 m, ~3 mm a pixel;
  a ball's blob centroid is good to ~0.5 px (1.5 mm) across the image, and the depth (from a
  second camera or the blob's size) is worse; 3 mm on each axis is a conservative middle.
- `dropout` 0.05: frames lost at random (motion blur, the pouch or the arm hiding the ball, a
  dropped USB frame).

Every frame is exposed at a simulation step (the frame clock rounded to the step, so its stamp
is exact); it is delivered `latency_s` after its stamp. The noise is white, isotropic and
Gaussian; there is no lens distortion or calibration bias (a fixed camera's repeatable error
would be calibrated out against the cradle, whose pose the encoders give).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from cellctl.errors import ConfigError
from cellctl.geometry import Array


class BallSample(NamedTuple):
    stamp: float  # [s] when the frame was exposed (the controller's clock)
    available: float  # [s] when the controller has it (stamp + latency)
    p: Array  # (3,) [m] the measured ball centre, in the rig frame W


@dataclass(frozen=True, kw_only=True)
class BallTrackerSpec:
    rate_hz: float = 120.0  # [Hz] frames
    latency_s: float = 0.015  # [s] exposure to the controller
    noise_m: float = 0.003  # [m] standard deviation on each axis
    dropout: float = 0.05  # [1] probability that a frame is lost

    def __post_init__(self) -> None:
        where = "ball tracker"
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0.0):
            raise ConfigError(f"{where}: rate_hz must be > 0, got {self.rate_hz}")
        for name in ("latency_s", "noise_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"{where}: {name} must be ≥ 0, got {value}")
        if not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"{where}: dropout must be in [0, 1), got {self.dropout}")


class BallTracker:
    """The camera: `observe(t, p)` every simulation step with the true ball centre; `ready(t)`
    returns the samples delivered by time t, each once, oldest first."""

    def __init__(self, spec: BallTrackerSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self._rng = rng
        self._next_frame: float | None = None  # [s] the next frame's exposure time
        self._pending: deque[BallSample] = deque()

    def observe(self, t: float, p: Array) -> None:
        """The simulation at time t [s] with the ball's true centre p (3,) [m]."""
        period = 1.0 / self.spec.rate_hz
        if self._next_frame is None:
            self._next_frame = t
        if t + 1e-9 < self._next_frame:
            return
        while self._next_frame <= t + 1e-9:
            self._next_frame += period
        if self.spec.dropout and self._rng.random() < self.spec.dropout:
            return
        measured = np.asarray(p, dtype=np.float64).copy()
        if self.spec.noise_m:
            measured += self.spec.noise_m * self._rng.standard_normal(3)
        self._pending.append(BallSample(t, t + self.spec.latency_s, measured))

    def ready(self, t: float) -> list[BallSample]:
        """The samples available at time t [s] not yet returned."""
        out: list[BallSample] = []
        while self._pending and self._pending[0].available <= t + 1e-9:
            out.append(self._pending.popleft())
        return out
