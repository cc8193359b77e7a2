"""Task files: every primitive, units, defaults, and errors that name the file, table and key."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from cellctl.errors import ConfigError
from cellctl.tasks import EllipticArc, Line, Task, load_task

ONE_OF_EACH = """
units = "mm"
[pen]
up = 12.0
down = -0.5
[speed]
draw = 30.0
travel = 90.0
approach = 15.0
retract = 25.0
[limits]
acceleration = 800.0
jerk = 9000.0
[path]
tolerance = 0.02
corner = 25.0

[[stroke]]
type = "line"
name = "bar"
from = [0, 0]
to = [10, 5]

[[stroke]]
type = "polyline"
points = [[0, 0], [10, 0], [10, 10]]
closed = true

[[stroke]]
type = "arc"
center = [1, 2]
radius = 5
start_angle = 90
end_angle = 0
direction = "cw"

[[stroke]]
type = "circle"
center = [-3, 4]
radius = 7
laps = 1.5

[[stroke]]
type = "ellipse"
center = [5, 5]
semi_axes = [20, 10]
rotation = 30
start_angle = 90
laps = 2
direction = "cw"
"""


def test_one_of_each_primitive(load_text: Callable[[str], Task]) -> None:
    task = load_text(ONE_OF_EACH)
    assert [s.kind for s in task.strokes] == ["line", "polyline", "arc", "circle", "ellipse"]
    assert task.pen_up == pytest.approx(0.012) and task.pen_down == pytest.approx(-0.0005)
    assert (task.draw_speed, task.travel_speed) == pytest.approx((0.03, 0.09))
    assert (task.approach_speed, task.retract_speed) == pytest.approx((0.015, 0.025))
    assert (task.acceleration, task.jerk) == pytest.approx((0.8, 9.0))
    assert task.tolerance == pytest.approx(2e-5)
    assert task.corner_angle == pytest.approx(math.radians(25.0))

    line, poly, arc, circle, ellipse = task.strokes
    assert line.name == "bar" and poly.name == "polyline#1"
    assert line.curves == (Line((0.0, 0.0), (0.01, 0.005)),)
    # closed: the last point joins the first
    assert len(poly.curves) == 3
    np.testing.assert_allclose(poly.end, [0.0, 0.0], atol=1e-15)
    # cw from 90° to 0°: a quarter turn clockwise, from the top of the circle to its right
    (a,) = arc.curves
    assert isinstance(a, EllipticArc) and a.sweep == pytest.approx(-math.pi / 2)
    np.testing.assert_allclose(arc.start, [0.001, 0.007], atol=1e-12)
    np.testing.assert_allclose(arc.end, [0.006, 0.002], atol=1e-12)
    mid = a.point(np.array([0.5]))[0]
    np.testing.assert_allclose(mid, [0.001 + 0.005 / math.sqrt(2), 0.002 + 0.005 / math.sqrt(2)])
    (c,) = circle.curves
    assert isinstance(c, EllipticArc) and c.sweep == pytest.approx(3 * math.pi)
    np.testing.assert_allclose(circle.end, [-0.01, 0.004], atol=1e-12)  # 1.5 laps: opposite side
    # ellipse rotated 30°, starting at its +b end, clockwise
    rot = math.radians(30.0)
    np.testing.assert_allclose(
        ellipse.start, [0.005 - 0.01 * math.sin(rot), 0.005 + 0.01 * math.cos(rot)], atol=1e-12
    )
    pts = ellipse.points()
    local = (pts - 0.005) @ np.array(
        [[math.cos(rot), -math.sin(rot)], [math.sin(rot), math.cos(rot)]]
    )
    np.testing.assert_allclose(
        (local[:, 0] / 0.02) ** 2 + (local[:, 1] / 0.01) ** 2, 1.0, atol=1e-9
    )
    e = ellipse.curves[0]
    assert isinstance(e, EllipticArc) and e.sweep == pytest.approx(-4 * math.pi)


def test_metres_and_millimetres_agree(load_text: Callable[[str], Task]) -> None:
    mm = load_text(
        '[speed]\ndraw = 40\n[[stroke]]\ntype = "circle"\ncenter = [10, 20]\nradius = 30\n'
    )
    m = load_text(
        'units = "m"\n[speed]\ndraw = 0.04\n[[stroke]]\ntype = "circle"\n'
        "center = [0.01, 0.02]\nradius = 0.03\n"
    )
    assert mm.draw_speed == pytest.approx(m.draw_speed) == pytest.approx(0.04)
    np.testing.assert_allclose(mm.strokes[0].points(), m.strokes[0].points(), atol=1e-15)
    # defaults are SI values, whatever the file's units
    assert mm.pen_up == m.pen_up == pytest.approx(0.010)
    assert mm.acceleration == m.acceleration == pytest.approx(1.0)


def test_defaults_and_name(write_task: Callable[..., Path]) -> None:
    task = load_task(
        write_task('[[stroke]]\ntype = "line"\nfrom = [0, 0]\nto = [1, 0]\n', "bar.toml")
    )
    assert task.name == "bar"
    assert task.pen_down == 0.0 and task.pen_up == pytest.approx(0.01)
    assert task.strokes[0].name == "line#0"


def test_continued_stroke_must_start_where_the_last_ended(
    load_text: Callable[[str], Task],
) -> None:
    ok = load_text(
        '[[stroke]]\ntype = "line"\nfrom = [0, 0]\nto = [10, 0]\n'
        '[[stroke]]\ntype = "arc"\ncontinue = true\ncenter = [10, 5]\nradius = 5\n'
        "start_angle = -90\nend_angle = 90\n"
    )
    assert ok.strokes[1].joined
    with pytest.raises(ConfigError, match=r"stroke\[1\]\.continue: starts 1 mm from"):
        load_text(
            '[[stroke]]\ntype = "line"\nfrom = [0, 0]\nto = [10, 0]\n'
            '[[stroke]]\ntype = "line"\ncontinue = true\nfrom = [11, 0]\nto = [20, 0]\n'
        )


LINE = '[[stroke]]\ntype = "line"\nfrom = [0, 0]\nto = [10, 0]\n'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('unit = "mm"\n' + LINE, r"top level: unknown key 'unit'"),
        ('units = "inch"\n' + LINE, r"units: is 'inch'; valid: 'mm', 'm'"),
        ("[speed]\ndraw = -5\n" + LINE, r"\[speed\]\.draw: must be positive, got -5"),
        ("[speed]\ndraw = 0\n" + LINE, r"\[speed\]\.draw: must be positive"),
        ('[speed]\ntravel = "fast"\n' + LINE, r"\[speed\]\.travel: must be a number, got str"),
        ("[speed]\ndraw = true\n" + LINE, r"\[speed\]\.draw: must be a number, got bool"),
        ("[speed]\ndrawing = 5\n" + LINE, r"\[speed\]: unknown key 'drawing'"),
        ("[limits]\njerk = -1\n" + LINE, r"\[limits\]\.jerk: must be positive"),
        ("[pen]\nup = 0\ndown = 0\n" + LINE, r"\[pen\]\.up: must be above pen\.down"),
        ("[path]\ncorner = 200\n" + LINE, r"\[path\]\.corner: must be below 180"),
        ("speed = 5\n" + LINE, r"\[speed\]: must be a table, got int"),
        ('units = "mm"\n', r"stroke: is required"),
        ("stroke = 3\n", r"stroke: must be a non-empty array of tables"),
        ('[[stroke]]\ntype = "spiral"\n', r"stroke\[0\]\.type: is 'spiral'; valid: 'line'"),
        ("[[stroke]]\nfrom = [0, 0]\n", r"stroke\[0\]\.type: is required"),
        ('[[stroke]]\ntype = "line"\nfrom = [0, 0]\n', r"stroke\[0\] \(line\)\.to: is required"),
        (  # before: "radius: is required" alone, though the cause is in the file
            '[[stroke]]\ntype = "circle"\nradious = 6\n',
            r"stroke\[0\] \(circle\)\.radius: is required \(is 'radious' a misspelling of it\?\)",
        ),
        (
            '[[stroke]]\ntype = "line"\nfrom = [0, 0]\nto = [1, 2, 3]\n',
            r"stroke\[0\] \(line\)\.to: must be \[x, y\]",
        ),
        (
            '[[stroke]]\ntype = "line"\nfrom = [0, 0]\nto = [0, 0]\n',
            r"stroke\[0\] \(line\)\.to: equals from",
        ),
        (
            LINE + '[[stroke]]\ntype = "circle"\nradius = 5\nradious = 6\n',
            r"stroke\[1\] \(circle\): unknown key 'radious'",
        ),
        (
            '[[stroke]]\ntype = "circle"\nradius = -5\n',
            r"stroke\[0\] \(circle\)\.radius: must be positive, got -5",
        ),
        (
            '[[stroke]]\ntype = "ellipse"\nsemi_axes = [5, 0]\n',
            r"stroke\[0\] \(ellipse\)\.semi_axes: must both be positive",
        ),
        (
            '[[stroke]]\ntype = "arc"\nradius = 5\nstart_angle = 10\nend_angle = 370\n',
            r"stroke\[0\] \(arc\)\.end_angle: equals start_angle",
        ),
        (
            '[[stroke]]\ntype = "arc"\nradius = 5\nstart_angle = 0\nend_angle = 9\n'
            'direction = "clockwise"\n',
            r"stroke\[0\] \(arc\)\.direction: is 'clockwise'; valid: 'ccw', 'cw'",
        ),
        (
            '[[stroke]]\ntype = "polyline"\npoints = [[0, 0], [0, 0]]\n',
            r"stroke\[0\] \(polyline\)\.points: points 0 and 1 coincide",
        ),
        (
            '[[stroke]]\ntype = "polyline"\npoints = [[0, 0], [1, "a"]]\n',
            r"stroke\[0\] \(polyline\)\.points: point 1 must be \[x, y\]",
        ),
        (
            '[[stroke]]\ntype = "polyline"\npoints = [[0, 0], [1, 1]]\nclosed = 1\n',
            r"stroke\[0\] \(polyline\)\.closed: must be true or false",
        ),
        (
            '[[stroke]]\ntype = "line"\ncontinue = true\nfrom = [0, 0]\nto = [1, 0]\n',
            r"stroke\[0\]\.continue: the first stroke has nothing to continue",
        ),
        ('[[stroke]]\ntype = "svg"\nfile = "missing.svg"\n', r"stroke\[0\] \(svg\)\.file: no SVG"),
        ("[[stroke]\n", r"not valid TOML"),
    ],
)
def test_malformed_files_name_the_key(
    write_task: Callable[[str], Path], text: str, message: str
) -> None:
    path = write_task(text)
    with pytest.raises(ConfigError, match=message) as info:
        load_task(path)
    assert str(info.value).startswith(f"{path}: "), "the message must name the file"


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nothing\.toml: cannot read the task file"):
        load_task(tmp_path / "nothing.toml")
