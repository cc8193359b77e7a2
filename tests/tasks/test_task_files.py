"""Every task file in cells/tasks loads and times; the seed task is the seed's; the logo's SVG."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellctl.tasks import EllipticArc, TimedPath, load_task

from .conftest import TASKS_DIR


def test_the_expected_tasks_are_there(timed_tasks: dict[str, TimedPath]) -> None:
    assert {"ellipse", "square", "logo", "out-of-reach"} <= set(timed_tasks)
    for name, path in timed_tasks.items():
        assert path.task.name == name
        assert path.duration > 1.0 and len(path.pen_down_points()) > 10


def test_seed_ellipse_file() -> None:
    task = load_task(TASKS_DIR / "ellipse.toml")
    ((curve,),) = [s.curves for s in task.strokes]
    assert isinstance(curve, EllipticArc)
    assert curve.center == (0.0, 0.0)
    np.testing.assert_allclose([curve.A, curve.B], [[0.050, 0.0], [0.0, 0.030]], atol=1e-15)
    assert curve.sweep == pytest.approx(2 * 2 * math.pi)  # two laps
    assert task.draw_speed == pytest.approx(0.064)
    assert (task.pen_down, task.pen_up) == pytest.approx((0.0, 0.010))


def test_logo_imports_its_svg(timed_tasks: dict[str, TimedPath]) -> None:
    path = timed_tasks["logo"]
    names = [s.name for s in path.task.strokes]
    assert len(names) == 4 and all(n.startswith("logo/") for n in names)
    assert any("#hexagon" in n for n in names) and any("#wave" in n for n in names)
    pts = path.pen_down_points()
    # On the page: x from the hexagon's left corner (5) to the tick's end (73); y from the
    # hexagon's top (25 − 17.32) to the tick's smooth quadratic, whose reflected control (59, 47)
    # lifts it to 317/7 at u = 1/7. At scale 0.8 mm per unit, centred on the palette origin:
    span = 0.8e-3 * np.array([73.0 - 5.0, 317.0 / 7.0 - (25.0 - 17.32)])
    np.testing.assert_allclose(np.ptp(pts[:, :2], axis=0), span, atol=1e-6)
    np.testing.assert_allclose((pts.min(0) + pts.max(0))[:2] / 2, 0.0, atol=2e-5)
    # the hexagon's six corners: its stroke stops six times
    hexagon = [s for s in path.segments if s.kind == "draw" and "#hexagon" in s.name]
    assert len(hexagon) == 6
