"""Task files (TOML) → `Task`: every key checked, errors naming the file, table and key.

The schema is documented in the package docstring and docs/tasks.md.
"""

from __future__ import annotations

import difflib
import itertools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.tasks._curves import Curve, EllipticArc, Line
from cellctl.tasks._svg import read_svg
from cellctl.tasks._task import Stroke, Task
from cellctl.tomlfile import read_toml

UNITS = {"mm": 1e-3, "m": 1.0}  # [m] per file length unit
DIRECTIONS = ("ccw", "cw")
MAX_EXTENT = 10.0  # [m] from the palette's origin: past any cell, a unit mistake
_PROBES = np.linspace(0.0, 1.0, 9)  # curve parameters a stroke's extent is checked at
JOIN_TOL = 1e-6  # [m] a joined stroke must start this close to where the previous one ended


class _Table:
    """One TOML table being read: typed getters that raise ConfigError naming file and key."""

    def __init__(self, data: Any, file: Path, where: str) -> None:
        self.file, self.where = file, where
        if not isinstance(data, dict):
            self.fail(None, f"must be a table, got {type(data).__name__}")
        self.data: dict[str, Any] = data
        self.used: set[str] = set()

    def fail(self, key: str | None, what: str) -> None:
        at = self.where if key is None else (f"{self.where}.{key}" if self.where else key)
        raise ConfigError(f"{self.file}: {at or 'top level'}: {what}")

    def _get(self, key: str, required: bool) -> Any:
        self.used.add(key)
        if key not in self.data and required:
            unread = [k for k in self.data if k not in self.used]
            near = difflib.get_close_matches(key, unread, n=1)
            hint = f" (is {near[0]!r} a misspelling of it?)" if near else ""
            self.fail(key, f"is required{hint}")
        return self.data.get(key)

    def number(self, key: str, default: float | None = None, *, positive: bool = False) -> float:
        value = self._get(key, default is None)
        if value is None:
            assert default is not None
            return default
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, f"must be a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value):
            self.fail(key, f"must be finite, got {value!r}")
        if positive and value <= 0:
            self.fail(key, f"must be positive, got {value!r}")
        return float(value)

    def string(self, key: str, default: str | None = None, choices: tuple[str, ...] = ()) -> str:
        value = self._get(key, default is None)
        if value is None:
            assert default is not None
            return default
        if not isinstance(value, str):
            self.fail(key, f"must be a string, got {type(value).__name__} {value!r}")
        if choices and value not in choices:
            self.fail(key, f"is {value!r}; valid: {', '.join(repr(c) for c in choices)}")
        return str(value)

    def boolean(self, key: str, default: bool) -> bool:
        value = self._get(key, False)
        if value is None:
            return default
        if not isinstance(value, bool):
            self.fail(key, f"must be true or false, got {value!r}")
        return bool(value)

    def point(self, key: str, default: tuple[float, float] | None = None) -> Array:
        value = self._get(key, default is None)
        if value is None:
            assert default is not None
            return np.array(default, dtype=float)
        return self._pair(key, value)

    def _pair(self, key: str, value: Any, what: str = "") -> Array:
        ok = isinstance(value, list) and len(value) == 2
        ok = ok and all(not isinstance(v, bool) and isinstance(v, int | float) for v in value)
        if not ok or not all(math.isfinite(v) for v in value):
            self.fail(key, f"{what}must be [x, y] (two numbers), got {value!r}")
        return np.array(value, dtype=float)

    def points(self, key: str) -> Array:
        value = self._get(key, True)
        if not isinstance(value, list) or len(value) < 2:
            self.fail(key, f"must be a list of at least two [x, y] points, got {value!r}")
        return np.array([self._pair(key, v, f"point {i} ") for i, v in enumerate(value)])

    def table(self, key: str) -> _Table:
        value = self._get(key, False)
        where = f"{self.where}.{key}" if self.where else key
        return _Table({} if value is None else value, self.file, f"[{where}]")

    def finish(self) -> None:
        """Refuse keys nobody read (typos must not pass silently)."""
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            known = ", ".join(sorted(self.used))
            self.fail(None, f"unknown key {', '.join(map(repr, unknown))}; known here: {known}")


def _sweep(t: _Table, start: float, end: float, direction: str) -> float:
    """Signed sweep [rad] from start to end going `direction`, in (0, 2π) in magnitude."""
    turn = (end - start) % (2 * math.pi)
    if direction == "cw":
        turn = turn - 2 * math.pi if turn > 0 else 0.0
    if abs(turn) < 1e-9:
        t.fail("end_angle", "equals start_angle: a zero (or full-turn) arc; use a circle")
    return turn


def _laps_sweep(t: _Table) -> float:
    laps = t.number("laps", 1.0, positive=True)
    sign = -1.0 if t.string("direction", "ccw", DIRECTIONS) == "cw" else 1.0
    return sign * 2 * math.pi * laps


def _line(t: _Table, k: float) -> list[Curve]:
    a, b = t.point("from") * k, t.point("to") * k
    if float(np.hypot(*(b - a))) == 0.0:
        t.fail("to", "equals from: a line of zero length")
    return [Line((a[0], a[1]), (b[0], b[1]))]


def _polyline(t: _Table, k: float) -> list[Curve]:
    pts = t.points("points") * k
    if t.boolean("closed", False):
        pts = np.vstack([pts, pts[:1]])
    curves: list[Curve] = []
    for i, (a, b) in enumerate(itertools.pairwise(pts)):
        if float(np.hypot(*(b - a))) == 0.0:
            t.fail("points", f"points {i} and {i + 1} coincide (a zero-length edge)")
        curves.append(Line((a[0], a[1]), (b[0], b[1])))
    return curves


def _arc(t: _Table, k: float) -> list[Curve]:
    c, r = t.point("center", (0.0, 0.0)) * k, t.number("radius", positive=True) * k
    start = math.radians(t.number("start_angle"))
    sweep = _sweep(
        t, start, math.radians(t.number("end_angle")), t.string("direction", "ccw", DIRECTIONS)
    )
    return [EllipticArc((c[0], c[1]), (r, 0.0), (0.0, r), start, sweep)]


def _circle(t: _Table, k: float) -> list[Curve]:
    c, r = t.point("center", (0.0, 0.0)) * k, t.number("radius", positive=True) * k
    start = math.radians(t.number("start_angle", 0.0))
    return [EllipticArc((c[0], c[1]), (r, 0.0), (0.0, r), start, _laps_sweep(t))]


def _ellipse(t: _Table, k: float) -> list[Curve]:
    c = t.point("center", (0.0, 0.0)) * k
    axes = t.point("semi_axes")
    if np.any(axes <= 0):
        t.fail("semi_axes", f"must both be positive, got {axes.tolist()}")
    a, b = axes * k
    rot = math.radians(t.number("rotation", 0.0))
    A = (a * math.cos(rot), a * math.sin(rot))
    B = (-b * math.sin(rot), b * math.cos(rot))
    start = math.radians(t.number("start_angle", 0.0))
    return [EllipticArc((c[0], c[1]), A, B, start, _laps_sweep(t))]


_BUILDERS: dict[str, Callable[[_Table, float], list[Curve]]] = {
    "line": _line,
    "polyline": _polyline,
    "arc": _arc,
    "circle": _circle,
    "ellipse": _ellipse,
}
STROKE_TYPES = (*_BUILDERS, "svg")


def _svg_strokes(t: _Table, k: float, name: str) -> list[Stroke]:
    rel = t.string("file")
    file = (t.file.parent / rel).resolve()
    if not file.is_file():
        t.fail("file", f"no SVG file {str(file)!r} (relative to the task file)")
    scale = t.number("scale", 1.0, positive=True) * k  # [m] per SVG user unit
    offset = t.point("offset", (0.0, 0.0)) * k
    flip = t.boolean("flip_y", True)
    center = t.boolean("center", False)
    subpaths = read_svg(file)
    # SVG's y points down the page: flipped, the drawing reads as on screen seen from above P.
    M = np.diag([scale, -scale if flip else scale])
    b = offset.copy()
    if center:
        pts = np.vstack([c.point(np.linspace(0, 1, 33)) for _, cs in subpaths for c in cs])
        b = b - M @ (0.5 * (pts.min(axis=0) + pts.max(axis=0)))
    return [
        Stroke(f"{name}{label}", "svg", tuple(c.transformed(M, b) for c in curves))
        for label, curves in subpaths
    ]


def _stroke(data: Any, file: Path, index: int, k: float) -> tuple[list[Stroke], bool]:
    t = _Table(data, file, f"stroke[{index}]")
    kind = t.string("type", choices=STROKE_TYPES)
    t.where = f"stroke[{index}] ({kind})"
    name = t.string("name", f"{kind}#{index}")
    joined = t.boolean("continue", False)
    if kind == "svg":
        strokes = _svg_strokes(t, k, name)
        if joined:
            t.fail("continue", "an svg stroke cannot continue the previous one")
    else:
        strokes = [Stroke(name, kind, tuple(_BUILDERS[kind](t, k)), joined)]
    t.finish()
    return strokes, joined


def parse_task(data: dict[str, Any], file: Path) -> Task:
    """A Task from a parsed TOML document; `file` names it in errors and anchors SVG paths."""
    top = _Table(data, file, "")
    units = top.string("units", "mm", tuple(UNITS))
    k = UNITS[units]
    name = top.string("name", file.stem)
    description = top.string("description", "")
    pen, speed, limits, path = (top.table(n) for n in ("pen", "speed", "limits", "path"))
    d = Task("", ())  # the defaults, in SI
    pen_down = pen.number("down", d.pen_down / k) * k
    pen_up = pen.number("up", d.pen_up / k) * k
    if pen_up <= pen_down:
        pen.fail("up", f"must be above pen.down ({pen_down / k:g} {units}), got {pen_up / k:g}")
    speeds = {
        key: speed.number(key, getattr(d, f"{key}_speed") / k, positive=True) * k
        for key in ("draw", "travel", "approach", "retract")
    }
    acceleration = limits.number("acceleration", d.acceleration / k, positive=True) * k
    jerk = limits.number("jerk", d.jerk / k, positive=True) * k
    tolerance = path.number("tolerance", d.tolerance / k, positive=True) * k
    corner = path.number("corner", math.degrees(d.corner_angle), positive=True)
    if corner >= 180.0:
        path.fail("corner", f"must be below 180 degrees, got {corner:g}")
    raw = top._get("stroke", True)
    if not isinstance(raw, list) or not raw:
        top.fail("stroke", "must be a non-empty array of tables ([[stroke]])")
    for sub in (pen, speed, limits, path):
        sub.finish()
    top.finish()
    strokes: list[Stroke] = []
    for i, item in enumerate(raw):
        new, joined = _stroke(item, file, i, k)
        for stroke in new:  # before any length is taken: ruckig and norms fail this far out
            reach = max(float(np.max(np.abs(c.point(_PROBES)))) for c in stroke.curves)
            if not reach <= MAX_EXTENT:
                raise ConfigError(
                    f"{file}: stroke {stroke.name} reaches {reach:.3g} m from the palette's "
                    f"origin; a task spans at most {MAX_EXTENT:g} m (are the units right?)"
                )
        if joined:
            where = f"{file}: stroke[{i}].continue"
            if not strokes:
                raise ConfigError(f"{where}: the first stroke has nothing to continue")
            gap = float(np.hypot(*(new[0].start - strokes[-1].end)))
            if gap > JOIN_TOL:
                raise ConfigError(
                    f"{where}: starts {gap / k:g} {units} from where stroke[{i - 1}] ends "
                    f"({np.round(strokes[-1].end / k, 4).tolist()} {units}); a continued stroke "
                    "must start there"
                )
        strokes.extend(new)
    return Task(
        name=name,
        strokes=tuple(strokes),
        pen_down=pen_down,
        pen_up=pen_up,
        draw_speed=speeds["draw"],
        travel_speed=speeds["travel"],
        approach_speed=speeds["approach"],
        retract_speed=speeds["retract"],
        acceleration=acceleration,
        jerk=jerk,
        tolerance=tolerance,
        corner_angle=math.radians(corner),
        source=file,
        description=description,
    )


def load_task(path: str | Path) -> Task:
    """Read and validate a task file; raises ConfigError naming the file, table and key."""
    file = Path(path)
    _, data = read_toml(file, "task file")
    return parse_task(data, file)
