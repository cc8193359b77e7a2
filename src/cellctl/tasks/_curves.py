"""The geometric primitives of a stroke in the palette plane, and their sampling.

Three curve kinds cover every primitive and every SVG path command: a line, an elliptic arc
c + A·cos θ + B·sin θ (circles, arcs, ellipses, SVG arcs), and a cubic Bézier (SVG quadratics
are raised to cubics exactly). All three stay the same kind under a 2-D affine map, so an SVG
transform is applied to their defining points, never to samples. Points are (x, y) [m] in P.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from cellctl.geometry import Array

# Gauss–Legendre nodes and weights on [0, 1] (5 points): arc length of a node interval exact to
# round-off for the smooth curves here, where a chord sum would be short by h²κ²/24.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(5)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W

MAX_TURN = 0.1  # [rad] largest tangent turn between two nodes, whatever the chord tolerance:
# the path's cubic Hermite in arc length then holds |dp/ds| = 1 to about 1e-5 (speed accuracy).
OVERSAMPLE = 129  # parameter samples used to estimate a curve's length and curvature
MAX_NODES = 20_000  # per curve: a cusp-like Bézier must not exhaust memory


class Curve(Protocol):
    """A C1 planar curve on u ∈ [0, 1]."""

    @property
    def straight(self) -> bool: ...

    def point(self, u: Array) -> Array:
        """(n, 2) [m] at parameters u (n,)."""
        ...

    def derivative(self, u: Array) -> Array:
        """(n, 2) [m] dp/du at parameters u (n,)."""
        ...

    def transformed(self, M: Array, b: Array) -> Curve:
        """The curve under p ↦ M·p + b, M (2, 2), b (2,)."""
        ...


def _vec(v: Array | tuple[float, float]) -> tuple[float, float]:
    return (float(v[0]), float(v[1]))


def _affine(M: Array, b: Array, p: tuple[float, float]) -> tuple[float, float]:
    return _vec(M @ np.asarray(p) + b)


@dataclass(frozen=True)
class Line:
    p0: tuple[float, float]  # [m]
    p1: tuple[float, float]  # [m]

    straight = True

    def point(self, u: Array) -> Array:
        a, b = np.asarray(self.p0), np.asarray(self.p1)
        return a + np.outer(u, b - a)

    def derivative(self, u: Array) -> Array:
        return np.tile(np.subtract(self.p1, self.p0), (len(u), 1))

    def transformed(self, M: Array, b: Array) -> Line:
        return Line(_affine(M, b, self.p0), _affine(M, b, self.p1))


@dataclass(frozen=True)
class EllipticArc:
    """p(θ) = center + A·cos θ + B·sin θ for θ from theta0 to theta0 + sweep (signed)."""

    center: tuple[float, float]  # [m]
    A: tuple[float, float]  # [m] the point at θ = 0, from the centre
    B: tuple[float, float]  # [m] the point at θ = 90°, from the centre
    theta0: float  # [rad]
    sweep: float  # [rad] > 0 turns from A towards B; several laps allowed

    straight = False

    def _theta(self, u: Array) -> Array:
        theta: Array = self.theta0 + self.sweep * np.asarray(u, dtype=float)
        return theta

    def point(self, u: Array) -> Array:
        th = self._theta(u)
        p: Array = np.asarray(self.center) + np.outer(np.cos(th), self.A)
        return p + np.outer(np.sin(th), self.B)

    def derivative(self, u: Array) -> Array:
        th = self._theta(u)
        d: Array = self.sweep * (np.outer(-np.sin(th), self.A) + np.outer(np.cos(th), self.B))
        return d

    def transformed(self, M: Array, b: Array) -> EllipticArc:
        return EllipticArc(
            _affine(M, b, self.center),
            _vec(M @ np.asarray(self.A)),
            _vec(M @ np.asarray(self.B)),
            self.theta0,
            self.sweep,
        )


@dataclass(frozen=True)
class Cubic:
    """A cubic Bézier with control points p0, c1, c2, p1."""

    p0: tuple[float, float]  # [m]
    c1: tuple[float, float]  # [m]
    c2: tuple[float, float]  # [m]
    p1: tuple[float, float]  # [m]

    straight = False

    def _ctrl(self) -> Array:
        return np.array([self.p0, self.c1, self.c2, self.p1])

    def point(self, u: Array) -> Array:
        u = np.asarray(u, dtype=float)[:, None]
        P = self._ctrl()
        w = 1.0 - u
        out: Array = w**3 * P[0] + 3 * w**2 * u * P[1] + 3 * w * u**2 * P[2] + u**3 * P[3]
        return out

    def derivative(self, u: Array) -> Array:
        u = np.asarray(u, dtype=float)[:, None]
        P = self._ctrl()
        w = 1.0 - u
        out: Array = 3 * (w**2 * (P[1] - P[0]) + 2 * w * u * (P[2] - P[1]) + u**2 * (P[3] - P[2]))
        return out

    def transformed(self, M: Array, b: Array) -> Cubic:
        return Cubic(*(_affine(M, b, p) for p in (self.p0, self.c1, self.c2, self.p1)))

    def split_at_cusps(self) -> list[Cubic]:
        """The curve cut where it stops and turns back (its derivative vanishes inside it, as
        in C 10 0 10 0 0 0): each cusp becomes a corner between two pieces, where the timing
        stops the pen, instead of a point of unbounded curvature that slowed the whole curve
        (a 20 mm out-and-back took 710 s)."""
        P = self._ctrl()
        d0, d1, d2 = P[1] - P[0], P[2] - P[1], P[3] - P[2]
        a, b, c = d0 - 2 * d1 + d2, 2 * (d1 - d0), d0  # B'(u) / 3 = a·u² + b·u + c
        size = float(np.ptp(P, axis=0).max())
        # A cusp zeroes both components: look where either does (a vertical curve's x' is 0).
        roots = {u for k in (0, 1) for u in _quadratic_roots(float(a[k]), float(b[k]), float(c[k]))}
        cusps = sorted(u for u in roots if 1e-6 < u < 1.0 - 1e-6 and self._turns_back(u, size))
        pieces: list[Cubic] = []
        rest, start = self, 0.0
        for u in cusps:
            head, rest = rest._split((u - start) / (1.0 - start))
            pieces.append(head)
            start = u
        return [*pieces, rest]

    def _turns_back(self, u: float, size: float) -> bool:
        """Whether the curve stops at u and leaves against the way it came (a stop on the way,
        as in C 30 0 0 0 30 0, goes on forward: nothing to cut)."""
        if float(np.linalg.norm(self.derivative(np.array([u]))[0])) > CUSP_SPEED * size:
            return False
        h = min(1e-3, u, 1.0 - u) / 2.0
        before, after = self.derivative(np.array([u - h, u + h]))
        return float(before @ after) < 0.0

    def _split(self, u: float) -> tuple[Cubic, Cubic]:
        """De Casteljau at u: the two cubics before and after it."""
        p0, c1, c2, p1 = self._ctrl()
        q0, q1, q2 = p0 + u * (c1 - p0), c1 + u * (c2 - c1), c2 + u * (p1 - c2)
        r0, r1 = q0 + u * (q1 - q0), q1 + u * (q2 - q1)
        s = r0 + u * (r1 - r0)
        before = Cubic(_vec(p0), _vec(q0), _vec(r0), _vec(s))
        after = Cubic(_vec(s), _vec(r1), _vec(q2), _vec(p1))
        return before, after


CUSP_SPEED = 1e-6  # |B'(u)| below this × the control polygon's size: the curve stops there


def _quadratic_roots(a: float, b: float, c: float) -> list[float]:
    """The real roots of a·u² + b·u + c (of b·u + c when a is 0; none when all vanish)."""
    if abs(a) < 1e-300:
        return [-c / b] if abs(b) > 1e-300 else []
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return []
    root = math.sqrt(disc)
    return [(-b - root) / (2.0 * a), (-b + root) / (2.0 * a)]


def quadratic(p0: Array, q: Array, p1: Array) -> Cubic:
    """The quadratic Bézier p0, q, p1 as the identical cubic."""
    p0, q, p1 = np.asarray(p0), np.asarray(q), np.asarray(p1)
    return Cubic(_vec(p0), _vec(p0 + 2 / 3 * (q - p0)), _vec(p1 + 2 / 3 * (q - p1)), _vec(p1))


def hermite_blend(pa: Array, ta: Array, pb: Array, tb: Array) -> Cubic:
    """The cubic leaving pa along unit ta and arriving at pb along unit tb (a corner blend)."""
    d = float(np.linalg.norm(pb - pa)) / 3.0
    return Cubic(_vec(pa), _vec(pa + d * ta), _vec(pb - d * tb), _vec(pb))


class Sampled(NamedTuple):
    """Nodes of one curve: enough for a cubic Hermite in arc length to reproduce it."""

    u: Array  # (n,) curve parameters
    p: Array  # (n, 2) [m] points
    tangent: Array  # (n, 2) unit tangents
    s: Array  # (n,) [m] arc length from the first node


def _unit_tangents(curve: Curve, u: Array, length: float) -> Array:
    """Unit tangents; where dp/du vanishes (a Bézier whose handle is on its end point), the
    direction of the chord to a nearby point, which is the limit tangent there."""
    d = curve.derivative(u)
    norm = np.linalg.norm(d, axis=1)
    small = norm <= 1e-9 * max(length, 1e-12)
    if np.any(small):
        eps = 1e-6
        ua = np.clip(u[small] - eps, 0.0, 1.0)
        ub = np.clip(u[small] + eps, 0.0, 1.0)
        d[small] = curve.point(ub) - curve.point(ua)
        norm[small] = np.linalg.norm(d[small], axis=1)
    out: Array = d / np.maximum(norm, 1e-300)[:, None]
    return out


def _interval_lengths(curve: Curve, u: Array) -> Array:
    """Arc length [m] of each interval [u_i, u_i+1], by Gauss–Legendre quadrature."""
    du = np.diff(u)
    q = u[:-1, None] + du[:, None] * _GL_X[None, :]  # (n-1, 5)
    speed = np.linalg.norm(curve.derivative(q.ravel()), axis=1).reshape(q.shape)
    lengths: Array = (speed * _GL_W).sum(axis=1) * du
    return lengths


def curve_length(curve: Curve, u0: float = 0.0, u1: float = 1.0) -> float:
    """Arc length [m] between u0 and u1."""
    u = np.linspace(u0, u1, 2 if curve.straight else OVERSAMPLE)
    return float(_interval_lengths(curve, u).sum())


def sample_curve(curve: Curve, tolerance: float, u0: float = 0.0, u1: float = 1.0) -> Sampled:
    """Nodes between u0 and u1, spaced so that their chords stay within `tolerance` [m] of the
    curve and no two consecutive tangents differ by more than MAX_TURN."""
    if curve.straight:
        u = np.array([u0, u1])
    else:
        fine = np.linspace(u0, u1, OVERSAMPLE)
        ds = _interval_lengths(curve, fine)
        length = float(ds.sum())
        t = _unit_tangents(curve, fine, length)
        turn = np.arccos(np.clip(np.einsum("ij,ij->i", t[:-1], t[1:]), -1.0, 1.0))
        kappa = turn / np.maximum(ds, 1e-300)  # [1/m] mean curvature of each fine interval
        # Nodes needed per fine interval: chord sag h²κ/8 ≤ tolerance and κh ≤ MAX_TURN.
        need = np.maximum(ds * np.sqrt(kappa / (8.0 * tolerance)), turn / MAX_TURN)
        cum = np.concatenate([[0.0], np.cumsum(need)])
        n = int(min(max(2, math.ceil(cum[-1])), MAX_NODES))
        u = np.interp(np.linspace(0.0, cum[-1], n + 1), cum, fine) if cum[-1] > 0 else fine[[0, -1]]
    p = curve.point(u)
    ds = _interval_lengths(curve, u)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    return Sampled(u, p, _unit_tangents(curve, u, float(s[-1])), s)


def u_at_length(curve: Curve, length: float, *, from_end: bool) -> float:
    """The parameter at arc length `length` [m] from the start (or from the end)."""
    u = np.linspace(0.0, 1.0, 2 if curve.straight else OVERSAMPLE)
    s = np.concatenate([[0.0], np.cumsum(_interval_lengths(curve, u))])
    target = s[-1] - length if from_end else length
    return float(np.interp(target, s, u))
