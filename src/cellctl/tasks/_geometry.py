"""A task's geometric path: rest-to-rest runs of C1 curve in P, ready to be timed.

The pen stops (a run ends) at each pen transition — the top and bottom of every approach and
retract — and inside a stroke wherever the tangent turns by more than the task's corner angle.
Gentler corners are rounded by a cubic blend that stays within the chord tolerance of the
corner, and tangent-continuous joints are merged, so that each run is C1 in arc length: the tip's
velocity stays continuous when a run is traversed at speed. Each run is a table of nodes
(point, unit tangent, arc length) for a cubic Hermite in arc length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cellctl.geometry import Array
from cellctl.tasks._curves import Curve, Sampled, curve_length, hermite_blend, sample_curve
from cellctl.tasks._curves import u_at_length as _u_at
from cellctl.tasks._task import Task

MERGE_ANGLE = 1e-3  # [rad] joints turning less than this are taken as tangent-continuous
KINDS = ("travel", "approach", "draw", "retract")


@dataclass
class Run:
    """One rest-to-rest stretch of path: nodes of a cubic Hermite in arc length s."""

    kind: str  # one of KINDS
    speed: float  # [m/s] the task's speed for this kind of move
    p: Array  # (n, 3) [m] points in P
    m: Array  # (n, 3) unit tangents dp/ds
    s: Array  # (n,) [m] arc length, from 0
    strokes: list[tuple[float, int]] = field(default_factory=list)  # (s where it starts, index)

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def max_curvature(self) -> float:
        """Largest |d²p/ds²| [1/m] of the Hermite: it is linear on each interval, so the ends
        of the intervals bound it."""
        h = np.diff(self.s)[:, None]
        dp = np.diff(self.p, axis=0)
        m0, m1 = self.m[:-1], self.m[1:]
        a0 = (6.0 * dp - (4.0 * m0 + 2.0 * m1) * h) / h**2
        a1 = (-6.0 * dp + (2.0 * m0 + 4.0 * m1) * h) / h**2
        return float(max(np.linalg.norm(a0, axis=1).max(), np.linalg.norm(a1, axis=1).max()))


def hermite(run: Run, s: Array) -> tuple[Array, Array]:
    """Points (n, 3) [m] and tangents dp/ds (n, 3) of the run at arc lengths s (n,)."""
    s = np.clip(s, 0.0, run.length)
    i = np.clip(np.searchsorted(run.s, s, side="right") - 1, 0, len(run.s) - 2)
    h = (run.s[i + 1] - run.s[i])[:, None]
    u = (s - run.s[i])[:, None] / h
    p0, p1, m0, m1 = run.p[i], run.p[i + 1], run.m[i] * h, run.m[i + 1] * h
    u2, u3 = u * u, u * u * u
    p = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1
    p += (u3 - u2) * m1
    d = ((6 * u2 - 6 * u) * (p0 - p1) + (3 * u2 - 4 * u + 1) * m0 + (3 * u2 - 2 * u) * m1) / h
    return p, d


def _straight(kind: str, speed: float, a: Array, b: Array) -> Run | None:
    length = float(np.linalg.norm(b - a))
    if length < 1e-9:
        return None
    t = (b - a) / length
    return Run(kind, speed, np.array([a, b]), np.array([t, t]), np.array([0.0, length]))


def _turn(t0: Array, t1: Array) -> float:
    return math.acos(max(-1.0, min(1.0, float(t0 @ t1))))


def _blend_length(turn: float, tolerance: float) -> float:
    """Trim [m] on each side of a corner whose cubic blend passes `tolerance` from the corner:
    the blend's midpoint lies l·sin(θ/2)·(1 − cos(θ/2)/2) from it."""
    half = 0.5 * turn
    return tolerance / (math.sin(half) * (1.0 - 0.5 * math.cos(half)))


def _pieces(curves: list[tuple[Curve, int]], task: Task) -> list[tuple[Sampled, int, bool]]:
    """Sampled pieces of one pen-down chain, with their stroke index and whether the pen stops
    before each; corner blends are inserted as pieces of their own."""
    tol = task.tolerance
    lengths = [curve_length(c) for c, _ in curves]
    ends = [(c.point(np.array([0.0, 1.0])), c.derivative(np.array([0.0, 1.0]))) for c, _ in curves]
    # Joint j lies between curve j and j + 1: its turn and the trim on each side.
    kinds: list[str] = []
    trims: list[float] = []
    for j in range(len(curves) - 1):
        ta = _tangent(curves[j][0], 1.0, ends[j][1][1], lengths[j])
        tb = _tangent(curves[j + 1][0], 0.0, ends[j + 1][1][0], lengths[j + 1])
        turn = _turn(ta, tb)
        if turn > task.corner_angle:
            kinds.append("stop")
        elif turn < MERGE_ANGLE:
            kinds.append("merge")
        else:
            kinds.append("blend")
        trims.append(
            min(_blend_length(turn, tol), 0.4 * lengths[j], 0.4 * lengths[j + 1])
            if kinds[-1] == "blend"
            else 0.0
        )
    out: list[tuple[Sampled, int, bool]] = []
    stop_before = True
    pending_blend: tuple[Array, Array] | None = None
    for i, (curve, stroke) in enumerate(curves):
        u0 = _u_at(curve, trims[i - 1], from_end=False) if i > 0 and trims[i - 1] > 0 else 0.0
        u1 = _u_at(curve, trims[i], from_end=True) if i < len(trims) and trims[i] > 0 else 1.0
        piece = sample_curve(curve, tol, u0, u1)
        if pending_blend is not None:
            pa, ta = pending_blend
            blend = hermite_blend(pa, ta, piece.p[0], piece.tangent[0])
            out.append((sample_curve(blend, tol), stroke, False))
            pending_blend = None
        out.append((piece, stroke, stop_before))
        if i < len(kinds):
            stop_before = kinds[i] == "stop"
            if kinds[i] == "blend":
                pending_blend = (piece.p[-1], piece.tangent[-1])
    return out


def _tangent(curve: Curve, u: float, d: Array, length: float) -> Array:
    norm = float(np.linalg.norm(d))
    if norm > 1e-9 * max(length, 1e-12):
        unit: Array = d / norm
        return unit
    ua, ub = (u, u + 1e-6) if u == 0.0 else (u - 1e-6, u)
    chord = curve.point(np.array([ub]))[0] - curve.point(np.array([ua]))[0]
    unit = chord / max(float(np.linalg.norm(chord)), 1e-300)
    return unit


def _lift(piece: Sampled, z: float) -> tuple[Array, Array]:
    n = len(piece.s)
    p = np.column_stack([piece.p, np.full(n, z)])
    m = np.column_stack([piece.tangent, np.zeros(n)])
    return p, m


def _draw_runs(pieces: list[tuple[Sampled, int, bool]], task: Task) -> list[Run]:
    runs: list[Run] = []
    for piece, stroke, stop_before in pieces:
        p, m = _lift(piece, task.pen_down)
        if stop_before or not runs:
            runs.append(Run("draw", task.draw_speed, p, m, piece.s.copy(), [(0.0, stroke)]))
            continue
        run = runs[-1]
        # Merge: one node at the joint, with the mean tangent (the two differ < MERGE_ANGLE).
        mean = run.m[-1] + m[0]
        run.m[-1] = mean / np.linalg.norm(mean)
        base = run.length
        if run.strokes[-1][1] != stroke:
            run.strokes.append((base, stroke))
        run.p = np.vstack([run.p, p[1:]])
        run.m = np.vstack([run.m, m[1:]])
        run.s = np.concatenate([run.s, base + piece.s[1:]])
    return [r for r in runs if r.length > 1e-9]


def task_runs(task: Task) -> list[Run]:
    """Every run of the task in order: approach, draw…, retract, travel, approach, …, retract.

    The path starts at rest at pen-up height above the first stroke's start and ends at rest
    above the last stroke's end; bringing the pen to the start is the robot's own move.
    """
    chains: list[list[tuple[Curve, int]]] = []
    for k, stroke in enumerate(task.strokes):
        if not stroke.joined or not chains:
            chains.append([])
        chains[-1].extend((c, k) for c in stroke.curves)
    up = np.array([0.0, 0.0, task.pen_up - task.pen_down])
    runs: list[Run] = []
    for chain in chains:
        draws = _draw_runs(_pieces(chain, task), task)
        if not draws:  # a chain shorter than a nanometre (an SVG speck scaled down): nothing
            continue
        start, end = draws[0].p[0], draws[-1].p[-1]
        if runs:
            travel = _straight("travel", task.travel_speed, runs[-1].p[-1], start + up)
            if travel is not None:
                travel.strokes = [(0.0, draws[0].strokes[0][1])]
                runs.append(travel)
        approach = _straight("approach", task.approach_speed, start + up, start)
        retract = _straight("retract", task.retract_speed, end, end + up)
        assert approach is not None and retract is not None  # pen_up > pen_down
        approach.strokes = [(0.0, draws[0].strokes[0][1])]
        retract.strokes = [(0.0, draws[-1].strokes[-1][1])]
        runs.extend([approach, *draws, retract])
    return runs
