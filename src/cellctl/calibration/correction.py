"""The tracker's field correction: a smooth polynomial over the source frame S, for the position
error [m] (in S) and the orientation error (a rotation vector [rad] in the receiver's frame, as
the simulated tracker makes it: R_meas = R·exp(δw(p))), fitted by the calibration.

Both errors are functions of the receiver's position only. The correction is valid over its
box (`center`, `half_size`, in S); beyond it the polynomial is held at the box's surface
instead of extrapolated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations_with_replacement

import numpy as np

from cellctl.geometry import Array, so3_exp


def monomials(degree: int) -> list[tuple[int, ...]]:
    """The monomials up to `degree` of (x, y, z), each as the axes it multiplies: () is 1."""
    terms: list[tuple[int, ...]] = [()]
    for d in range(1, degree + 1):
        terms.extend(combinations_with_replacement(range(3), d))
    return terms


def features(p_S: Array, center: Array, half_size: Array, degree: int) -> Array:
    """The monomials (N, F) of positions (N, 3) [m], normalized to the box and clamped to it."""
    x = np.clip((np.atleast_2d(p_S) - center) / half_size, -1.0, 1.0)
    cols = [np.prod(x[:, list(m)], axis=1) if m else np.ones(len(x)) for m in monomials(degree)]
    return np.stack(cols, axis=1)


@dataclass(frozen=True)
class DistortionCorrection:
    """A smooth correction of the tracker's position and orientation over the source frame."""

    center: Array  # (3,) [m] the box's centre, in S
    half_size: Array  # (3,) [m] its half-extent per axis
    degree: int  # of the polynomial
    position_coefs: Array  # (F, 3) [m] per monomial of the normalized position
    angle_coefs: Array  # (F, 3) [rad]

    def __post_init__(self) -> None:
        F = len(monomials(self.degree))
        for name in ("position_coefs", "angle_coefs"):
            shape = np.shape(getattr(self, name))
            if shape != (F, 3):
                raise ValueError(f"DistortionCorrection.{name}: shape {shape}, need ({F}, 3)")
        if np.shape(self.center) != (3,) or np.shape(self.half_size) != (3,):
            raise ValueError("DistortionCorrection.center and half_size: 3 numbers each")
        if not np.all(np.asarray(self.half_size) > 0.0):
            raise ValueError(f"DistortionCorrection.half_size must be > 0, got {self.half_size}")

    def error_at(self, p_S: Array) -> tuple[Array, Array]:
        """The fitted distortion (position [m], rotation vector [rad]) at positions (N, 3)."""
        f = features(p_S, self.center, self.half_size, self.degree)
        return f @ self.position_coefs, f @ self.angle_coefs

    def correct(self, X_SR: Array) -> Array:
        """X_SR (4, 4) with the fitted distortion at its position removed."""
        dp, dw = self.error_at(X_SR[:3, 3])
        X = np.eye(4)
        X[:3, :3] = X_SR[:3, :3] @ so3_exp(-dw[0])
        X[:3, 3] = X_SR[:3, 3] - dp[0]
        return X

    def contains(self, p_S: Array) -> bool:
        """Whether a position [m] lies in the box the correction was fitted over."""
        return bool(np.all(np.abs(np.asarray(p_S) - self.center) <= self.half_size))

    @property
    def terms(self) -> int:
        return math.comb(self.degree + 3, 3)
