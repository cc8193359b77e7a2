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
microseconds, fit for a 1 kHz tick; the filter and the glide are computed in `update`. Both
work on floats, not numpy: on six components and 3 × 3 rotations numpy's cost per call was
most of their time (update 115 → ≈ 22 µs, pose 12 → ≈ 5 µs hot; the same results to rounding).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cellctl.estimation._glide import Piece, State, bounded_glide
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
        self._max_jerk = [s.max_glide_jerk_m_s3] * 3 + [s.max_glide_jerk_rad_s3] * 3
        self._stamp: float | None = None
        self._R = np.eye(3)  # the rotation chart's centre, R_c
        self._R_flat = self._R.ravel().tolist()  # R_c row by row, for the float paths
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
        m = X_SR[:3, :4].ravel().tolist()
        if not (math.isfinite(stamp) and all(map(math.isfinite, m))):
            raise ValueError(f"tracker sample at stamp {stamp} is not finite: {X_SR[:3].tolist()}")
        if self._stamp is None:
            self._set_chart(np.array(X_SR[:3, :3], dtype=float))
            self._kf.reset(
                np.array([m[3], m[7], m[11], 0.0, 0.0, 0.0]), (1.0, 10.0, 100.0)
            )  # [m/s]², [m/s²]², [m/s³]²: unknown
        elif stamp <= self._stamp:
            return  # an old or repeated sample: nothing new
        else:
            self._kf.step(stamp - self._stamp, [m[3], m[7], m[11], *_chart_log(self._R_flat, m)])
            _, _, _, (x, _, _, _), (y, _, _, _), (z, _, _, _) = self._kf.states  # φ's value
            if math.sqrt(x * x + y * y + z * z) > self.spec.recentre_rad:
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
        px, py, pz, wx, wy, wz = piece.value(t, self.spec.max_prediction_s)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _mul3(piece.R_flat, _exp(wx, wy, wz))
        return np.array(
            [[r00, r01, r02, px], [r10, r11, r12, py], [r20, r21, r22, pz], [0.0, 0.0, 0.0, 1.0]]
        )

    def _join(self, t: float) -> None:
        """A new piece from t [s] on, gliding from the current one onto the new prediction."""
        s = self.spec
        assert self._stamp is not None
        new = Piece(
            t, self._stamp, self._kf.states, self._R, omega=s.glide_rate, R_flat=self._R_flat
        )
        old = self._piece
        if old is not None and s.glide_rate > 0.0 and self._samples > s.settle_samples:
            now = new.state(t, s.max_prediction_s)
            if old.R is new.R:
                error: list[State] = [
                    (a0 - b0, a1 - b1, a2 - b2)
                    for (a0, a1, a2), (b0, b1, b2) in zip(
                        old.state(t, s.max_prediction_s), now, strict=True
                    )
                ]
            else:
                state = _rechart(np.array(old.state(t, s.max_prediction_s)).T, old.R, new.R)
                error = [(e0, e1, e2) for e0, e1, e2 in (state - np.array(now).T).T.tolist()]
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
        self._set_chart(R_new)

    def _set_chart(self, R: Array) -> None:
        self._R, self._R_flat = R, R.ravel().tolist()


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


def _chart_log(R_c: Sequence[float], m: Sequence[float]) -> tuple[float, float, float]:
    """so3_log(R_cᵀ·R) on floats: R_c (3, 3) row by row, R in m, an X_SR[:3, :4] row by row."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = R_c
    r00, r01, r02, _, r10, r11, r12, _, r20, r21, r22, _ = m
    d00 = a00 * r00 + a10 * r10 + a20 * r20
    d11 = a01 * r01 + a11 * r11 + a21 * r21
    d22 = a02 * r02 + a12 * r12 + a22 * r22
    vx = (a02 * r01 + a12 * r11 + a22 * r21) - (a01 * r02 + a11 * r12 + a21 * r22)
    vy = (a00 * r02 + a10 * r12 + a20 * r22) - (a02 * r00 + a12 * r10 + a22 * r20)
    vz = (a01 * r00 + a11 * r10 + a21 * r20) - (a00 * r01 + a10 * r11 + a20 * r21)
    # As so3_log: the angle from atan2 (robust near 0), the vector from the skew part.
    sin = math.sqrt(vx * vx + vy * vy + vz * vz) / 2.0
    angle = math.atan2(sin, (d00 + d11 + d22 - 1.0) / 2.0)
    scale = 0.5 if angle < 1e-9 else 0.5 * (angle / math.sin(angle))
    return vx * scale, vy * scale, vz * scale


def _exp(wx: float, wy: float, wz: float) -> tuple[float, ...]:
    """so3_exp for the servo tick: Rodrigues on floats, (3, 3) row by row."""
    theta2 = wx * wx + wy * wy + wz * wz
    if theta2 < 1e-12:
        a, b = 1.0, 0.5
    else:
        theta = math.sqrt(theta2)
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta2
    return (
        1.0 - b * (wy * wy + wz * wz),
        b * wx * wy - a * wz,
        b * wx * wz + a * wy,
        b * wx * wy + a * wz,
        1.0 - b * (wx * wx + wz * wz),
        b * wy * wz - a * wx,
        b * wx * wz - a * wy,
        b * wy * wz + a * wx,
        1.0 - b * (wx * wx + wy * wy),
    )


def _mul3(a: Sequence[float], b: Sequence[float]) -> tuple[float, ...]:
    """The product of two 3 × 3 matrices given row by row, row by row."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = a
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = b
    return (
        a00 * b00 + a01 * b10 + a02 * b20,
        a00 * b01 + a01 * b11 + a02 * b21,
        a00 * b02 + a01 * b12 + a02 * b22,
        a10 * b00 + a11 * b10 + a12 * b20,
        a10 * b01 + a11 * b11 + a12 * b21,
        a10 * b02 + a11 * b12 + a12 * b22,
        a20 * b00 + a21 * b10 + a22 * b20,
        a20 * b01 + a21 * b11 + a22 * b21,
        a20 * b02 + a21 * b12 + a22 * b22,
    )
