"""Timing: a task's runs → `TimedPath`, a dense, C1 trajectory of the pen tip in P.

Each run is timed by ruckig on its arc length s, rest to rest, within the task's speed for that
kind of move and its acceleration and jerk limits. Along a curve the tip accelerates by s̈ along
the tangent and by κ·ṡ² across it, so the run's cruise speed is lowered until κ_max·v² stays
within NORMAL_SHARE of the acceleration limit, and ruckig gets what is left of a budget of
BUDGET·limit for s̈: |a| ≤ limit holds on the whole run (the rest of the budget absorbs the
Hermite table's small interpolation error). A smooth curve is thus run through at a constant
speed, only its ends ramped.

The trajectory is tabulated every dt (positions and velocities) and read back by a cubic
Hermite in time, which keeps it C1 and costs a few microseconds per `at` call.
"""

from __future__ import annotations

import math
from array import array
from bisect import bisect_right
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from ruckig import InputParameter, Result, Ruckig, Trajectory

from cellctl.errors import CellctlError, ConfigError
from cellctl.geometry import Array
from cellctl.tasks._geometry import Run, hermite, task_runs
from cellctl.tasks._task import Task

MAX_DURATION = 3600.0  # [s] a task tabulated every millisecond: 3.6 M samples, ≈ 170 MB
BUDGET = 0.9  # [-] share of the acceleration limit the timing plans with
NORMAL_SHARE = 0.5  # [-] share of the limit left to κ·v² at cruise speed on curves


class TaskPoint(NamedTuple):
    """Where the task wants the pen tip at one instant."""

    p_P: Array  # (3,) [m] tip position in the palette frame P
    v_P: Array  # (3,) [m/s] tip velocity in P
    pen_down: bool  # drawing (True on a stroke, False on travel, approach and retract)


class Segment(NamedTuple):
    """One stretch of the timed path: a move of one kind, within one stroke."""

    t0: float  # [s] start
    t1: float  # [s] end
    kind: str  # "travel", "approach", "draw" or "retract"
    stroke: int  # index into Task.strokes: the stroke drawn, approached, left or travelled to
    name: str  # that stroke's name

    @property
    def pen_down(self) -> bool:
        return self.kind == "draw"


def _time_run(run: Run, accel: float, jerk: float) -> tuple[Trajectory, float]:
    """A rest-to-rest ruckig trajectory of s over the run, and its cruise speed [m/s]."""
    kappa = run.max_curvature()
    speed = run.speed
    if kappa > 0.0:
        speed = min(speed, math.sqrt(NORMAL_SHARE * accel / kappa))
    normal = kappa * speed * speed  # [m/s²] at cruise, the worst case along the run
    tangential = math.sqrt(max((BUDGET * accel) ** 2 - normal**2, 0.0))
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [run.length], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [speed], [tangential], [jerk]
    trajectory = Trajectory(1)
    result = Ruckig(1).calculate(inp, trajectory)
    if result != Result.Working:
        raise CellctlError(
            f"ruckig could not time a {run.kind} run of {run.length * 1e3:.3f} mm "
            f"(v {speed:g} m/s, a {tangential:g} m/s², j {jerk:g} m/s³): {result}"
        )
    return trajectory, speed


class TimedPath:
    """The pen tip's trajectory in P over [0, duration]: at(t), sample(t), the drawn points.

    Built by `time_task`. The table holds p and v every dt; between nodes a cubic Hermite in time
    interpolates, so position and velocity are continuous everywhere.
    """

    def __init__(
        self,
        times: Array,
        *,
        p: Array,
        v: Array,
        segments: tuple[Segment, ...],
        draw_runs: list[Run],
        task: Task,
    ) -> None:
        self.task = task
        self.segments = segments
        self.duration = float(times[-1])  # [s]
        self.dt = float(times[1] - times[0])  # [s] the table's step
        self._n = len(times) - 1  # intervals
        self._inv_dt = 1.0 / self.dt
        self._p, self._v = p.copy(), v.copy()
        self._p.flags.writeable = False
        self._v.flags.writeable = False
        # Flat rows (px, py, pz, vx·dt, vy·dt, vz·dt) for the per-tick path: plain floats, since
        # numpy's per-call overhead on 3-vectors would cost several times the arithmetic.
        self._rows = array("d", np.column_stack([p, v * self.dt]).ravel().tolist())
        self._starts = [s.t0 for s in segments]
        self._pen = [s.pen_down for s in segments]
        self._draw_runs = draw_runs

    def at(self, t: float) -> TaskPoint:
        """The reference at time t [s], clipped to [0, duration]."""
        if not t > 0.0:
            t = 0.0
        elif t > self.duration:
            t = self.duration
        x = t * self._inv_dt
        i = int(x)
        if i >= self._n:
            i = self._n - 1
        u = x - i
        r = self._rows
        k = 6 * i
        u2 = u * u
        u3 = u2 * u
        h00, h10, h01, h11 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, 3 * u2 - 2 * u3, u3 - u2
        g00, g10, g11 = (6 * u2 - 6 * u) * self._inv_dt, 3 * u2 - 4 * u + 1, 3 * u2 - 2 * u
        g10, g11 = g10 * self._inv_dt, g11 * self._inv_dt
        p0x, p0y, p0z, m0x, m0y, m0z = r[k], r[k + 1], r[k + 2], r[k + 3], r[k + 4], r[k + 5]
        p1x, p1y, p1z, m1x, m1y, m1z = r[k + 6], r[k + 7], r[k + 8], r[k + 9], r[k + 10], r[k + 11]
        return TaskPoint(
            np.array(
                (
                    h00 * p0x + h10 * m0x + h01 * p1x + h11 * m1x,
                    h00 * p0y + h10 * m0y + h01 * p1y + h11 * m1y,
                    h00 * p0z + h10 * m0z + h01 * p1z + h11 * m1z,
                )
            ),
            np.array(
                (
                    g00 * (p0x - p1x) + g10 * m0x + g11 * m1x,
                    g00 * (p0y - p1y) + g10 * m0y + g11 * m1y,
                    g00 * (p0z - p1z) + g10 * m0z + g11 * m1z,
                )
            ),
            self._pen[bisect_right(self._starts, t) - 1],
        )

    def sample_full(self, t: Array) -> tuple[Array, Array, NDArray[np.bool_]]:
        """Positions (N, 3) [m], velocities (N, 3) [m/s] and pen_down (N,) at times t (N,) [s]."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        x = t * self._inv_dt
        i = np.minimum(x.astype(np.int64), self._n - 1)
        u = (x - i)[:, None]
        p0, p1 = self._p[i], self._p[i + 1]
        m0, m1 = self._v[i] * self.dt, self._v[i + 1] * self.dt
        u2, u3 = u * u, u * u * u
        p = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (3 * u2 - 2 * u3) * p1
        p += (u3 - u2) * m1
        v = (6 * u2 - 6 * u) * (p0 - p1) + (3 * u2 - 4 * u + 1) * m0 + (3 * u2 - 2 * u) * m1
        seg = np.searchsorted(np.array(self._starts), t, side="right") - 1
        pen = np.array(self._pen, dtype=bool)[seg]
        return p, v * self._inv_dt, pen

    def sample(self, t: Array) -> tuple[Array, NDArray[np.bool_]]:
        """Positions (N, 3) [m] and pen_down (N,) at times t (N,) [s], vectorized."""
        p, _, pen = self.sample_full(t)
        return p, pen

    def segment_at(self, t: float) -> Segment:
        """The segment running at time t [s] (clipped to [0, duration])."""
        t = min(max(t, 0.0), self.duration)
        return self.segments[bisect_right(self._starts, t) - 1]

    def pen_down_strokes(self, spacing: float = 5e-4) -> list[Array]:
        """The drawn curves, one (M, 3) [m] array per pen-down run, points ≤ `spacing` apart."""
        out = []
        for run in self._draw_runs:
            n = max(2, math.ceil(run.length / spacing) + 1)
            s = np.union1d(np.linspace(0.0, run.length, n), run.s)
            out.append(hermite(run, s)[0])
        return out

    def pen_down_points(self, spacing: float = 5e-4) -> Array:
        """(M, 3) [m] dense points of all the drawn strokes, in drawing order."""
        return np.vstack(self.pen_down_strokes(spacing))

    def __repr__(self) -> str:
        return (
            f"TimedPath({self.task.name!r}, {self.duration:.3f} s, "
            f"{len(self.segments)} segments, dt {self.dt:g} s)"
        )


def time_task(task: Task, *, dt: float = 1e-3) -> TimedPath:
    """Time every run of the task and tabulate the whole trajectory every dt [s]."""
    if not dt > 0.0:
        raise ValueError(f"dt must be positive, got {dt!r}")
    where = str(task.source) if task.source is not None else f"task {task.name!r}"
    runs = task_runs(task)
    if not runs:
        raise ConfigError(f"{where}: every stroke is shorter than a nanometre: nothing to draw")
    timed = [_time_run(run, task.acceleration, task.jerk)[0] for run in runs]
    starts = np.concatenate([[0.0], np.cumsum([tr.duration for tr in timed])])
    duration = float(starts[-1])
    if duration > MAX_DURATION:  # before tabulating it every dt
        raise ConfigError(
            f"{where}: the task takes {duration:.4g} s at its speeds, more than {MAX_DURATION:g} "
            "s (a speed far too low, or too many laps?)"
        )
    n = max(2, math.ceil(duration / dt))
    times = np.linspace(0.0, duration, n + 1)
    which = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(runs) - 1)
    p = np.empty((len(times), 3))
    v = np.empty((len(times), 3))
    segments: list[Segment] = []
    for k, (run, tr) in enumerate(zip(runs, timed, strict=True)):
        idx = np.flatnonzero(which == k)
        local = times[idx] - starts[k]
        s = np.empty(len(idx))
        sd = np.empty(len(idx))
        for j, tau in enumerate(local.tolist()):
            pos, vel, _ = tr.at_time(tau)
            s[j], sd[j] = pos[0], vel[0]
        pk, dk = hermite(run, s)
        p[idx], v[idx] = pk, dk * sd[:, None]
        # A segment per stroke the run passes through (joined strokes share one run).
        for j, (s0, stroke) in enumerate(run.strokes):
            t0 = starts[k] if j == 0 else starts[k] + _time_at(tr, s0)
            segments.append(Segment(float(t0), 0.0, run.kind, stroke, task.strokes[stroke].name))
    ends = [seg.t0 for seg in segments[1:]] + [duration]
    segments = [seg._replace(t1=float(t1)) for seg, t1 in zip(segments, ends, strict=True)]
    draw_runs = [r for r in runs if r.kind == "draw"]
    return TimedPath(times, p=p, v=v, segments=tuple(segments), draw_runs=draw_runs, task=task)


def _time_at(trajectory: Trajectory, s: float) -> float:
    """The time [s] at which the run reaches arc length s (s is reached: the run is monotone)."""
    t = trajectory.get_first_time_at_position(0, s)
    return float(t) if t is not None else float(trajectory.duration)
