"""The palette pose at servo rate from tracker samples, latency compensated.

A Kalman filter per translational axis and per component of the rotation vector (in a chart
X_SR = R_c·exp(φ) about a recent estimate R_c, moved on when |φ| grows), of constant-jerk order
by default: the palette's motion is smooth, so a model that carries its acceleration and jerk
predicts through the tracker's latency without lag, and a low process noise then filters most
of the jitter. Each sample is folded in at its own stamp; the pose asked for at any later time
is the prediction of the latest estimate.

Each new estimate moves the prediction a little. Handed straight to the servo chain, those
steps would be acceleration spikes in the joint targets, and a setpoint stream that sees the
target's jerk jump past its limit has to treat it as a stepping target (measured: 2× the tip
error). The output therefore glides from the old prediction onto the new one (a critically
damped third-order decay, time constant `blend_s`, slowed where the glide's own jerk would pass
`max_glide_jerk_*`): it is twice continuously differentiable with bounded jerk, and since every
piece decays onto a prediction, not a lagged copy of one, it adds no lag to a smooth motion.

`pose(t)` only evaluates the current piece (a polynomial and an exponential): a few
microseconds, fit for a 1 kHz tick; the filter and the glide are computed in `update`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cellctl.estimation._glide import Piece, bounded_glide
from cellctl.estimation._kalman import PolynomialKalman
from cellctl.geometry import Array, so3_exp, so3_log

ORDERS = (2, 3, 4)


@dataclass(frozen=True)
class EstimatorSpec:
    """The filter's model, its output glide, and the tracker's noise it expects."""

    position_noise_m: float = 0.15e-3 / math.sqrt(3)  # [m] per axis, the tracker's jitter
    angle_noise_rad: float = math.radians(0.025) / math.sqrt(3)  # [rad] per axis
    order: int = 4  # states per component: 2 const. velocity, 3 const. acceleration, 4 const. jerk
    # White noise on the highest derivative, as its amplitude density: [m/s^(order−1)/√Hz]
    # and [rad/s^(order−1)/√Hz]. Lower filters more and lags a motion that leaves the model.
    position_process_density: float = 0.1
    angle_process_density: float = 1.0
    blend_s: float = 0.025  # [s] time constant 1/ω of the glide onto each new prediction; 0: jump
    max_glide_jerk_m_s3: float = 8.0  # [m/s³] per axis, the glide's own jerk
    max_glide_jerk_rad_s3: float = 80.0  # [rad/s³] per axis
    settle_samples: int = 24  # the first samples jump: the filter is still converging
    max_prediction_s: float = 0.25  # [s] the pose is held beyond this after the last sample
    recentre_rad: float = 0.5  # [rad] move the rotation chart on past this

    def __post_init__(self) -> None:
        if self.order not in ORDERS:
            raise ValueError(
                f"EstimatorSpec.order {self.order}; valid: {', '.join(map(str, ORDERS))}"
            )
        positive = (
            "position_noise_m",
            "angle_noise_rad",
            "position_process_density",
            "angle_process_density",
            "max_glide_jerk_m_s3",
            "max_glide_jerk_rad_s3",
            "max_prediction_s",
            "recentre_rad",
        )
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"EstimatorSpec.{name} must be > 0, got {getattr(self, name)}")
        if self.blend_s < 0.0 or self.settle_samples < 0:
            raise ValueError("EstimatorSpec.blend_s and settle_samples must be ≥ 0")

    @property
    def glide_rate(self) -> float:
        """ω [1/s] of the glide (0: none)."""
        return 1.0 / self.blend_s if self.blend_s > 0.0 else 0.0


class PaletteEstimator:
    """X_SR̂(t) from stamped samples; pose(t) predicts to any time after the last sample."""

    def __init__(self, spec: EstimatorSpec | None = None) -> None:
        self.spec = s = spec or EstimatorSpec()
        self._kf = PolynomialKalman(
            s.order,
            np.array([s.position_noise_m] * 3 + [s.angle_noise_rad] * 3) ** 2,
            np.array([s.position_process_density] * 3 + [s.angle_process_density] * 3),
        )
        self._max_jerk = np.array([s.max_glide_jerk_m_s3] * 3 + [s.max_glide_jerk_rad_s3] * 3)
        self._stamp: float | None = None
        self._R = np.eye(3)  # the rotation chart's centre, R_c
        self._samples = 0
        self._piece: Piece | None = None
        self._previous: Piece | None = None
        self._asked = -math.inf  # [s] the latest time pose() was asked for

    @property
    def last_stamp(self) -> float | None:
        return self._stamp

    def update(self, stamp: float, X_SR: Array) -> None:
        """Fold in one sample taken at `stamp` [s]; X_SR (4, 4) [m]. A sample that is not
        finite is refused (ValueError): it would poison the filter for good."""
        if not (math.isfinite(stamp) and np.all(np.isfinite(X_SR[:3, :4]))):
            raise ValueError(f"tracker sample at stamp {stamp} is not finite: {X_SR[:3].tolist()}")
        if self._stamp is None:
            self._R = np.array(X_SR[:3, :3], dtype=float)
            self._kf.reset(
                np.concatenate([X_SR[:3, 3], np.zeros(3)]), (1.0, 10.0, 100.0)
            )  # [m/s]², [m/s²]², [m/s³]²: unknown
        elif stamp <= self._stamp:
            return  # an old or repeated sample: nothing new
        else:
            z = np.concatenate([X_SR[:3, 3], so3_log(self._R.T @ X_SR[:3, :3])])
            self._kf.step(stamp - self._stamp, z)
            if np.linalg.norm(self._kf.x[3:, 0]) > self.spec.recentre_rad:
                self._recentre()
        self._stamp = stamp
        self._samples += 1
        self._join(max(self._asked, stamp))

    def pose(self, t: float) -> Array:
        """Predicted X_SR (4, 4) at time t [s], glided (twice differentiable in t)."""
        piece = self._piece
        if piece is None:
            raise RuntimeError("no tracker sample yet")
        if t > self._asked:
            self._asked = t
        elif t < piece.t0 and self._previous is not None:
            piece = self._previous  # asked for a time before the latest join
        y = piece.value(t, self.spec.max_prediction_s)
        X = np.empty((4, 4))
        X[:3, :3] = piece.R @ _exp(y[3], y[4], y[5])
        X[:3, 3] = y[:3]
        X[3] = (0.0, 0.0, 0.0, 1.0)
        return X

    def _join(self, t: float) -> None:
        """A new piece from t [s] on, gliding from the current one onto the new prediction."""
        s = self.spec
        assert self._stamp is not None
        new = Piece(t, self._stamp, self._kf.x.copy(), self._R, omega=s.glide_rate)
        old = self._piece
        if old is not None and s.glide_rate > 0.0 and self._samples > s.settle_samples:
            state = old.state(t, s.max_prediction_s)
            if old.R is not new.R:
                state = _rechart(state, old.R, new.R)
            error = state - new.state(t, s.max_prediction_s)
            new.c, new.omega = bounded_glide(error, s.glide_rate, self._max_jerk)
        self._previous, self._piece = old, new

    def _recentre(self) -> None:
        """Move the chart's centre to the current estimate, carrying the state over (the
        covariance is the same in every direction of the chart, so it stays)."""
        kf, R_new = self._kf, self._R @ so3_exp(self._kf.x[3:, 0])
        x = kf.x.T.copy()  # (n, 6)
        k = min(kf.order, 3)
        x[:k] = _rechart(x[:k], self._R, R_new)
        kf.x = x.T.copy()
        self._R = R_new


def _rechart(state: Array, R_old: Array, R_new: Array) -> Array:
    """Value and derivatives (k ≤ 3, 6) of a motion, from the chart about R_old to the chart
    about R_new (the rotation part; the position stays), by central differences over ±1 ms."""
    h, k = 1e-3, len(state)
    D = R_new.T @ R_old
    phi = [
        so3_log(D @ so3_exp(sum(state[d, 3:] * tau**d / math.factorial(d) for d in range(k))))
        for tau in (-h, 0.0, h)
    ]
    out = state.copy()
    out[0, 3:] = phi[1]
    if k > 1:
        out[1, 3:] = (phi[2] - phi[0]) / (2.0 * h)
    if k > 2:
        out[2, 3:] = (phi[2] - 2.0 * phi[1] + phi[0]) / (h * h)
    return out


def _exp(wx: float, wy: float, wz: float) -> Array:
    """so3_exp for the servo tick: Rodrigues on floats (3, 3)."""
    theta2 = wx * wx + wy * wy + wz * wz
    if theta2 < 1e-12:
        a, b = 1.0, 0.5
    else:
        theta = math.sqrt(theta2)
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta2
    return np.array(
        [
            [1.0 - b * (wy * wy + wz * wz), b * wx * wy - a * wz, b * wx * wz + a * wy],
            [b * wx * wy + a * wz, 1.0 - b * (wx * wx + wz * wz), b * wy * wz - a * wx],
            [b * wx * wz - a * wy, b * wy * wz + a * wx, 1.0 - b * (wx * wx + wy * wy)],
        ]
    )
