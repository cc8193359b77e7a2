"""The ball's flight estimated from the tracker's samples: a ballistic least-squares fit that
starts from the arm encoders' estimate.

In flight (drag-free, the rig's default) the ball's centre is

    p(t) = p0 + v0·τ − ½·g·τ²·ẑ,    τ = t − t0

linear in the state x = (p0, v0) at a reference time t0. The encoders' estimate of the release
(catch.py) is the prior, x̂₀ with a diagonal covariance (`prior_position_sd`, `prior_speed_sd`
on each axis); each sample z_i (noise σ on each axis) adds its information, so the estimate is
the weighted least squares (equivalently a Kalman filter run over the batch):

    (P₀⁻¹ + Σ Hᵢᵀ Hᵢ / σ²) · x = P₀⁻¹ · x̂₀ + Σ Hᵢᵀ (zᵢ + ½ g τᵢ² ẑ) / σ²,   Hᵢ = [1, τᵢ]

per axis (the axes are independent). With no sample it is the encoders' estimate; after a few
it is the camera's. With drag on the fit ignores it (a few % of gravity for this ball); the
prediction from its state uses the drag the controller assumes.
"""

from __future__ import annotations

import numpy as np

from cellctl.dynamics.juggler.ball import BallState
from cellctl.errors import ConfigError
from cellctl.geometry import Array


class BallFit:
    """Sufficient statistics of the samples, per axis, and the prior."""

    def __init__(
        self,
        prior: BallState,
        t0: float,
        *,
        g: float,
        noise_sd: float,
        prior_position_sd: float,
        prior_speed_sd: float,
    ) -> None:
        if not (prior_position_sd > 0.0 and prior_speed_sd > 0.0):
            raise ConfigError("ball fit: the prior's standard deviations must be > 0")
        self.t0 = t0  # [s]
        self.g = g  # [m/s²]
        self.count = 0
        w = 1.0 / max(noise_sd, 1e-6) ** 2  # [1/m²] a sample's weight
        self._w = w
        self._info = np.diag([1.0 / prior_position_sd**2, 1.0 / prior_speed_sd**2])  # (2, 2)
        self._rhs = np.stack([prior.p * self._info[0, 0], prior.v * self._info[1, 1]])  # (2, 3)

    def add(self, t: float, p: Array) -> None:
        """A sample: the ball's centre p (3,) [m] measured at time t [s]."""
        tau = t - self.t0
        z = np.asarray(p, dtype=np.float64) + np.array([0.0, 0.0, 0.5 * self.g * tau * tau])
        h = np.array([1.0, tau])
        self._info += self._w * np.outer(h, h)
        self._rhs += self._w * np.outer(h, z)
        self.count += 1

    def state(self, t: float) -> BallState:
        """The estimated ball (position [m], velocity [m/s]) at time t [s]."""
        x = np.linalg.solve(self._info, self._rhs)  # (2, 3): p0, v0
        tau = t - self.t0
        gz = np.array([0.0, 0.0, -self.g])
        return BallState(x[0] + x[1] * tau + 0.5 * gz * tau * tau, x[1] + gz * tau)

    def velocity_sd(self) -> float:
        """[m/s] the estimate's standard deviation of v0 on one axis (the same on each)."""
        return float(np.sqrt(np.linalg.inv(self._info)[1, 1]))
