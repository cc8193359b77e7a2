"""Timing: speed, acceleration and continuity of TimedPath, measured numerically; at vs sample."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from cellctl.errors import ConfigError
from cellctl.tasks import Task, TimedPath, load_task

H = 1e-4  # [s] the numerical step: ten per table interval


def dense(path: TimedPath) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(0.0, path.duration, H)
    p, v, pen = path.sample_full(t)
    return t, p, v, pen


def test_limits_and_continuity(timed_tasks: dict[str, TimedPath]) -> None:
    for name, path in timed_tasks.items():
        task = path.task
        t, p, v, _ = dense(path)
        speed = np.linalg.norm(v, axis=1)
        accel = np.linalg.norm(np.diff(v, axis=0), axis=1) / H
        # C1: the positions' differences are the velocities (no jump in p), and the velocities
        # change by at most a_max·H per step (no jump in v).
        np.testing.assert_allclose(np.diff(p, axis=0) / H, (v[1:] + v[:-1]) / 2, atol=1e-5)
        assert accel.max() <= task.acceleration, name
        assert accel.max() > 0.5 * task.acceleration, f"{name}: the limit is never approached"
        for seg in path.segments:
            inside = (t >= seg.t0) & (t <= seg.t1)
            limit = getattr(task, f"{'draw' if seg.kind == 'draw' else seg.kind}_speed")
            assert speed[inside].max() <= limit * (1 + 1e-4), (name, seg)
        # at rest at both ends, pen up above the first stroke's start and the last one's end
        for point, xy in (
            (path.at(0.0), task.strokes[0].start),
            (path.at(1e9), task.strokes[-1].end),
        ):
            np.testing.assert_allclose(point.p_P, [*xy, task.pen_up], atol=1e-12)
            np.testing.assert_allclose(point.v_P, 0.0, atol=1e-12)
            assert not point.pen_down


def test_at_matches_sample_and_clips(timed_tasks: dict[str, TimedPath]) -> None:
    path = timed_tasks["square"]
    rng = np.random.default_rng(3)
    t = np.concatenate([rng.uniform(-1.0, path.duration + 1.0, 500), [0.0, path.duration]])
    t = np.concatenate([t, [s.t0 for s in path.segments]])  # exactly on the pen transitions
    p, v, pen = path.sample_full(t)
    p2, pen2 = path.sample(t)
    np.testing.assert_array_equal(p, p2)
    np.testing.assert_array_equal(pen, pen2)
    for k, tk in enumerate(t.tolist()):
        point = path.at(tk)
        np.testing.assert_allclose(point.p_P, p[k], atol=1e-15)
        np.testing.assert_allclose(point.v_P, v[k], atol=1e-13)
        assert point.pen_down == pen[k] == path.segment_at(tk).pen_down
    assert path.at(-5.0).p_P.tolist() == path.at(0.0).p_P.tolist()


def test_at_is_fast(timed_tasks: dict[str, TimedPath]) -> None:
    path = timed_tasks["ellipse"]
    ts = np.linspace(0.0, path.duration, 20_000).tolist()
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        for t in ts:
            path.at(t)
        best = min(best, (time.perf_counter() - start) / len(ts))
    print(f"TimedPath.at: {best * 1e6:.2f} µs per call")
    assert best < 25e-6  # ≈4 µs measured; generous for a loaded shared machine


def test_seed_ellipse(timed_tasks: dict[str, TimedPath]) -> None:
    path = timed_tasks["ellipse"]
    pts = path.pen_down_points(5e-5)
    np.testing.assert_allclose((pts[:, 0] / 0.050) ** 2 + (pts[:, 1] / 0.030) ** 2, 1.0, atol=1e-5)
    np.testing.assert_allclose(pts[:, 2], 0.0, atol=1e-15)
    assert np.ptp(pts[:, 0]) == pytest.approx(0.100, abs=1e-6)
    assert np.ptp(pts[:, 1]) == pytest.approx(0.060, abs=1e-6)
    (draw,) = [s for s in path.segments if s.kind == "draw"]
    assert [s.kind for s in path.segments] == ["approach", "draw", "retract"]
    # two laps at ≈4 s each; 64 mm/s constant between the ramps
    assert draw.t1 - draw.t0 == pytest.approx(8.0, abs=0.15)
    t, _, v, pen = dense(path)
    cruise = (t > draw.t0 + 0.3) & (t < draw.t1 - 0.3)
    np.testing.assert_allclose(np.linalg.norm(v[cruise], axis=1), 0.064, rtol=1e-4)
    assert pen[cruise].all() and not pen[t < draw.t0].any() and not pen[t > draw.t1].any()
    # the angle swept around the centre while drawing is two full turns
    p, _ = path.sample(t[(t >= draw.t0) & (t <= draw.t1)])
    turns = np.unwrap(np.arctan2(p[:, 1] / 0.03, p[:, 0] / 0.05))
    assert (turns[-1] - turns[0]) / (2 * math.pi) == pytest.approx(2.0, abs=1e-4)


def test_sharp_corners_stop_and_tangent_joints_do_not(timed_tasks: dict[str, TimedPath]) -> None:
    path = timed_tasks["square"]
    draws = [s for s in path.segments if s.kind == "draw"]
    assert [s.name for s in draws].count("square") == 4  # one run per edge: 90° corners stop
    for s in draws[:4]:  # at rest, to the table's interpolation (nodes every dt, not on t0)
        assert np.linalg.norm(path.at(s.t0).v_P) < 1e-5
    # "D edges" (polyline) → "D bow" (arc, continue = true) meet tangentially: no stop
    bow = next(s for s in draws if s.name == "D bow")
    assert np.linalg.norm(path.at(bow.t0).v_P) == pytest.approx(path.task.draw_speed, rel=1e-3)
    assert path.at(bow.t0).pen_down and path.at(bow.t0 - 1e-3).pen_down


@pytest.mark.parametrize("turn_deg", [3.0, 9.5])
def test_gentle_corner_is_blended_within_tolerance(
    load_text: Callable[[str], Task], turn_deg: float
) -> None:
    y = 30.0 * math.tan(math.radians(turn_deg))
    line = f'[[stroke]]\ntype = "polyline"\npoints = [[0, 0], [30, 0], [60, {y}]]\n'
    task = load_text("[path]\ncorner = 15\ntolerance = 0.05\n" + line)
    path = task.timed()
    assert [s.kind for s in path.segments].count("draw") == 1  # no stop at the corner
    pts = path.pen_down_points(1e-5)
    gap = np.hypot(pts[:, 0] - 0.030, pts[:, 1]).min()  # the blend passes inside the corner
    assert 0.04e-3 < gap <= 0.05e-3 + 1e-9
    t, _, v, _ = dense(path)
    near = np.hypot(*(path.sample(t)[0][:, :2] - [0.030, 0.0]).T) < 1e-3
    assert np.linalg.norm(v[near], axis=1).min() > 0.9 * task.draw_speed  # taken at speed
    sharp = load_text(f"[path]\ncorner = {turn_deg - 1}\n" + line)
    assert [s.kind for s in sharp.timed().segments].count("draw") == 2  # sharper: a stop


def test_tight_curve_slows_to_keep_the_acceleration(load_text: Callable[[str], Task]) -> None:
    task = load_text(
        '[speed]\ndraw = 100\n[limits]\nacceleration = 1000\n[[stroke]]\ntype = "circle"\n'
        "radius = 2\nlaps = 3\n"
    )
    path = task.timed()
    t, _, v, _ = dense(path)
    (draw,) = [s for s in path.segments if s.kind == "draw"]
    speed = np.linalg.norm(v[(t > draw.t0) & (t < draw.t1)], axis=1)
    # v²/r ≤ half the limit: √(0.5 · 1 m/s² · 2 mm) = 31.6 mm/s, not the 100 asked for
    assert speed.max() == pytest.approx(math.sqrt(0.5 * 1.0 * 0.002), rel=1e-3)
    accel = np.linalg.norm(np.diff(v, axis=0), axis=1) / H
    assert accel.max() <= task.acceleration


def test_coarser_table_stays_close(timed_tasks: dict[str, TimedPath]) -> None:
    fine = timed_tasks["logo"]
    coarse = fine.task.timed(dt=5e-3)
    assert coarse.duration == pytest.approx(fine.duration, abs=1e-12)
    t = np.linspace(0.0, fine.duration, 3000)
    assert np.abs(coarse.sample(t)[0] - fine.sample(t)[0]).max() < 1e-6  # [m]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        # Before: "zip() argument 2 is longer than argument 1".
        ('[[stroke]]\ntype = "line"\nfrom = [0, 0]\nto = [1e-9, 0]\n', "shorter than a nanometre"),
        ('[[stroke]]\ntype = "circle"\nradius = 1e-9\n', "shorter than a nanometre"),
        # Before: ruckig's "maximum acceleration limit -nan"; a 1 km line took 32 s first.
        (
            '[[stroke]]\ntype = "line"\nfrom = [0, 0]\nto = [1e300, 0]\n',
            "stroke line#0 reaches 1e\\+297 m .* at most 10 m",
        ),
        ('[[stroke]]\ntype = "line"\nfrom = [0, 0]\nto = [1e6, 0]\n', "reaches 1e\\+03 m"),
        # Before: "Unable to allocate 72.8 TiB"; 10,000 laps took 5 GB and 23 s.
        (
            '[speed]\ndraw = 1e-9\n[[stroke]]\ntype = "line"\nfrom = [0, 0]\nto = [10, 0]\n',
            "takes 1e\\+10 s at its speeds, more than 3600 s",
        ),
        ('[[stroke]]\ntype = "circle"\nradius = 10\nlaps = 10000\n', "more than 3600 s"),
    ],
)
def test_a_task_that_cannot_be_timed_is_refused_at_once_by_name(
    write_task: Callable[[str], Path], text: str, message: str
) -> None:
    start = time.monotonic()
    with pytest.raises(ConfigError, match=message):
        load_task(write_task(text)).timed()
    assert time.monotonic() - start < 2.0
