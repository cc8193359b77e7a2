"""SVG import against known geometry: path commands, shapes, transforms, and the task stroke."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from cellctl.errors import ConfigError
from cellctl.tasks import Cubic, Curve, EllipticArc, Line, Task, parse_path, read_svg
from cellctl.tasks._curves import sample_curve
from cellctl.tasks._svg import PathError, parse_transform


def points(curves: list[Curve], n: int = 50) -> np.ndarray:
    u = np.linspace(0.0, 1.0, n)
    return np.vstack([c.point(u) for c in curves])


def corners(curves: list[Curve]) -> np.ndarray:
    return np.array([c.point(np.zeros(1))[0] for c in curves] + [curves[-1].point(np.ones(1))[0]])


SQUARE = [[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]]


@pytest.mark.parametrize(
    "d",
    [
        "M0 0 L10 0 L10 10 L0 10 Z",
        "M0,0 H10 V10 H0 Z",
        "m0 0 h10 v10 h-10 z",
        "M0 0 l10 0 0 10 -10 0 z",  # implicit repeats of l
        "M0 0 10 0 10 10 0 10 Z",  # implicit L after M
        "M0-0L10,0,10,10L0,10Z",  # no separators where a sign separates
    ],
)
def test_square_paths(d: str) -> None:
    (square,) = parse_path(d)
    assert all(isinstance(c, Line) for c in square)
    np.testing.assert_allclose(corners(square), SQUARE)


def test_cubic_and_smooth_cubic() -> None:
    (sub,) = parse_path("M0 0 C 0 10 10 10 10 0 S 20 -10 20 0")
    c1, c2 = sub
    assert c1 == Cubic((0, 0), (0, 10), (10, 10), (10, 0))
    # S reflects the previous second control point (10, 10) about (10, 0)
    assert c2 == Cubic((10, 0), (10, -10), (20, -10), (20, 0))
    # a cubic's midpoint is (p0 + 3 c1 + 3 c2 + p1) / 8
    np.testing.assert_allclose(c1.point(np.array([0.5]))[0], [5.0, 7.5])
    (rel,) = parse_path("m0 0 c 0 10 10 10 10 0 s 10 -10 10 0")
    assert rel == sub


def test_quadratic_and_smooth_quadratic() -> None:
    (sub,) = parse_path("M0 0 Q 5 10 10 0 T 20 0")
    q1, q2 = sub
    # a quadratic's midpoint is (p0 + 2 q + p1) / 4
    np.testing.assert_allclose(q1.point(np.array([0.5]))[0], [5.0, 5.0])
    np.testing.assert_allclose(q2.point(np.array([0.5]))[0], [15.0, -5.0])  # q reflected: (15, -10)
    (rel,) = parse_path("m0 0 q 5 10 10 0 t 10 0")
    np.testing.assert_allclose(points(rel), points(sub))


def test_arcs_land_on_their_circle() -> None:
    # a semicircle of radius 10 about the origin, sweep-flag 1 (positive angle direction)
    ((arc,),) = parse_path("M10 0 A10 10 0 0 1 -10 0")
    assert isinstance(arc, EllipticArc)
    pts = points([arc])
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), 10.0, atol=1e-12)
    assert pts[:, 1].min() > -1e-9  # through +y (SVG's positive angle direction)
    np.testing.assert_allclose(arc.point(np.array([0.5]))[0], [0.0, 10.0], atol=1e-12)
    # the other sweep goes through −y; compact flags ("01") and a relative endpoint
    ((other,),) = parse_path("M10 0 a10 10 0 00-20 0")
    np.testing.assert_allclose(other.point(np.array([0.5]))[0], [0.0, -10.0], atol=1e-12)


def test_large_arc_and_rotated_ellipse() -> None:
    ((small,),) = parse_path("M0 0 A5 5 0 0 1 5 5")
    ((large,),) = parse_path("M0 0 A5 5 0 1 1 5 5")
    assert isinstance(small, EllipticArc) and isinstance(large, EllipticArc)
    assert abs(small.sweep) == pytest.approx(math.pi / 2)
    assert abs(large.sweep) == pytest.approx(3 * math.pi / 2)
    # an ellipse rx 20, ry 10 rotated 90°: its x extent is ry
    ((e,),) = parse_path("M0 -20 A20 10 90 1 1 0 20")
    pts = points([e], 400)
    assert np.abs(pts[:, 0]).max() == pytest.approx(10.0, rel=1e-4)


def test_arc_radii_too_small_are_scaled_up() -> None:
    ((arc,),) = parse_path("M0 0 A1 1 0 0 1 10 0")  # radius 1 cannot span 10: becomes 5
    # sweep 1 turns the positive way from θ = π (the start, left of the centre) through 3π/2
    np.testing.assert_allclose(arc.point(np.array([0.5]))[0], [5.0, -5.0], atol=1e-12)


def test_subpaths_and_number_formats() -> None:
    subs = parse_path("M0 0 L1.5.5 M 1e1 0 l-1E1 0 z m 2 2 l 1 0")
    assert len(subs) == 3
    np.testing.assert_allclose(corners(subs[0]), [[0, 0], [1.5, 0.5]])
    # "z" then "m": relative to the closed subpath's start (10, 0)
    np.testing.assert_allclose(corners(subs[2]), [[12, 2], [13, 2]])


@pytest.mark.parametrize(
    ("d", "message"),
    [
        ("L 1 1", "must start with M"),
        ("M 0 0 L 1", "expected a number"),
        ("M 0 0 A 1 1 0 2 0 1 1", "expected an arc flag"),
        ("M 0 0 X 1 1", "expected a command"),
        ("M 0 0 L", "has no numbers"),
    ],
)
def test_bad_path_data(d: str, message: str) -> None:
    with pytest.raises(PathError, match=message):
        parse_path(d)


def test_transforms() -> None:
    np.testing.assert_allclose(parse_transform("translate(3 4) scale(2)") @ [1, 1, 1], [5, 6, 1])
    np.testing.assert_allclose(parse_transform("rotate(90)") @ [1, 0, 1], [0, 1, 1], atol=1e-15)
    np.testing.assert_allclose(parse_transform("rotate(90 1 1)") @ [2, 1, 1], [1, 2, 1])
    np.testing.assert_allclose(parse_transform("matrix(1 0 0 1 5 6)") @ [0, 0, 1], [5, 6, 1])
    with pytest.raises(PathError, match="has 3 numbers"):
        parse_transform("translate(1 2 3)")


SVG = """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100"
     xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape">
  <inkscape:grid/>
  <defs><path d="M 0 0 L 99 99"/></defs>
  <g transform="translate(10 20)">
    <rect x="0" y="0" width="30" height="20"/>
    <circle cx="50" cy="0" r="5" transform="scale(2)"/>
  </g>
  <path d="M 0 0 L 5 5" style="display:none"/>
  <polyline points="0,0 1,0 1,1"/>
</svg>
"""


def test_svg_file_shapes_groups_and_transforms(tmp_path: Path) -> None:
    path = tmp_path / "shapes.svg"
    path.write_text(SVG)
    subpaths = read_svg(path)
    assert len(subpaths) == 3, [label for label, _ in subpaths]  # defs and hidden skipped
    (_, rect), (_, circle), (_, poly) = subpaths
    np.testing.assert_allclose(corners(rect), [[10, 20], [40, 20], [40, 40], [10, 40], [10, 20]])
    pts = points(circle)  # scale(2) inside translate(10 20): centre (110, 20), radius 10
    np.testing.assert_allclose(np.hypot(pts[:, 0] - 110, pts[:, 1] - 20), 10.0, atol=1e-12)
    np.testing.assert_allclose(corners(poly), [[0, 0], [1, 0], [1, 1]])


def test_svg_refuses_text(tmp_path: Path) -> None:
    path = tmp_path / "text.svg"
    path.write_text('<svg xmlns="http://www.w3.org/2000/svg"><text>hi</text></svg>')
    with pytest.raises(ConfigError, match=r"text\.svg: /text\[0\]: <text> is not supported"):
        read_svg(path)
    path.write_text("<svg><path d='M0 0 L1 1'/></svg>")  # no SVG namespace
    with pytest.raises(ConfigError, match="not an SVG"):
        read_svg(path)
    path.write_text('<svg xmlns="http://www.w3.org/2000/svg"><path d="M0 0 Q"/></svg>')
    with pytest.raises(ConfigError, match=r"/path\[0\]: command 'Q' at character 6 has no numbers"):
        read_svg(path)


def test_svg_stroke_in_the_task(load_text: Callable[[str], Task], tmp_path: Path) -> None:
    (tmp_path / "sq.svg").write_text(
        '<svg xmlns="http://www.w3.org/2000/svg"><path d="M0 0 h10 v10 h-10 z M20 0 '
        'a5 5 0 0 1 10 0"/></svg>'
    )
    task = load_text(
        '[[stroke]]\ntype = "svg"\nname = "sq"\nfile = "sq.svg"\nscale = 2\noffset = [1, 1]\n'
    )
    square, arc = task.strokes
    assert square.kind == arc.kind == "svg" and square.name.startswith("sq/path[0]")
    # y flipped (SVG's y is down), scaled 2 (mm per user unit), offset 1 mm
    expected = (np.array(SQUARE) * [2, -2] + 1) * 1e-3
    np.testing.assert_allclose(corners(list(square.curves)), expected, atol=1e-15)
    # the arc's centre (25, 0) → (51, 1) mm, radius 10 mm, bulging up the page (−y in SVG): +y here
    pts = arc.points()
    np.testing.assert_allclose(np.hypot(pts[:, 0] - 0.051, pts[:, 1] - 0.001), 0.010, atol=1e-12)
    assert pts[:, 1].min() > 0.001 - 1e-12
    centred = load_text('[[stroke]]\ntype = "svg"\nfile = "sq.svg"\ncenter = true\n')
    allpts = np.vstack([s.points() for s in centred.strokes])
    np.testing.assert_allclose((allpts.min(0) + allpts.max(0)) / 2, 0.0, atol=1e-6)


def test_sampling_meets_the_chord_tolerance() -> None:
    arc = EllipticArc((0.0, 0.0), (0.03, 0.0), (0.0, 0.03), 0.0, 2 * math.pi)
    tol = 5e-5
    s = sample_curve(arc, tol)
    mid = (s.p[1:] + s.p[:-1]) / 2  # chord midpoints: the farthest from the circle
    sag = 0.03 - np.hypot(mid[:, 0], mid[:, 1])
    assert sag.max() <= tol and sag.max() > tol / 20  # within tolerance, not wastefully dense
    assert s.s[-1] == pytest.approx(2 * math.pi * 0.03, rel=1e-12)


def test_a_cubic_is_cut_where_it_turns_back_and_only_there() -> None:
    out_and_back = Cubic((0.0, 0.0), (10.0, 0.0), (10.0, 0.0), (0.0, 0.0))  # C 10 0 10 0 0 0
    first, second = out_and_back.split_at_cusps()
    u = np.linspace(0.0, 1.0, 201)
    whole = out_and_back.point(u)
    np.testing.assert_allclose(
        np.vstack([first.point(u), second.point(u)]),
        np.vstack([out_and_back.point(u / 2), out_and_back.point(0.5 + u / 2)]),
        atol=1e-12,
    )  # the same curve, cut at u = 0.5
    assert first.p1 == second.p0 == pytest.approx((7.5, 0.0))  # at the tip, 7.5 out
    assert whole[:, 0].max() == pytest.approx(7.5)
    vertical = Cubic((0.0, 0.0), (0.0, 10.0), (0.0, 10.0), (0.0, 0.0))  # x' is 0 throughout
    assert len(vertical.split_at_cusps()) == 2
    # A pause on the way (the derivative vanishes, the direction goes on) and smooth curves
    # stay whole.
    assert len(Cubic((0.0, 0.0), (30.0, 0.0), (0.0, 0.0), (30.0, 0.0)).split_at_cusps()) == 1
    assert len(Cubic((0.0, 0.0), (10.0, 10.0), (20.0, 10.0), (30.0, 0.0)).split_at_cusps()) == 1


def test_an_svg_cusp_stops_the_pen_instead_of_slowing_the_whole_curve(
    load_text: Callable[[str], Task], tmp_path: Path
) -> None:
    """Before, the cusp's unbounded curvature set the whole stroke's speed: 710 s for 20 mm."""
    (tmp_path / "cusp.svg").write_text(
        '<svg xmlns="http://www.w3.org/2000/svg"><path d="M0 0 C 10 0 10 0 0 0"/></svg>'
    )
    path = load_text('[[stroke]]\ntype = "svg"\nfile = "cusp.svg"\n').timed()
    assert path.duration < 5.0
    drawn = np.vstack(path.pen_down_strokes(spacing=1e-4))
    assert drawn[:, 0].max() == pytest.approx(7.5e-3, abs=5e-5)  # to the tip and back
    assert np.abs(drawn[:, 1]).max() < 1e-9
