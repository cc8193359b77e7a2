"""SVG import: the path data of an SVG file as planar curves, one list per subpath.

A small reader on purpose (no dependency): `<path>` with every command (M L H V C S Q T A Z, each
absolute or relative, implicit repeats, compact numbers like `1.5.5` and arc flags like `0110`),
the basic shapes written as paths (`line`, `polyline`, `polygon`, `rect`, `circle`, `ellipse`),
and `transform` attributes on them and on their groups. Text, `<use>` and images are refused
(convert them to paths in the editor); definitions (`defs`, `clipPath`, `marker`, …) and
elements of other namespaces are skipped.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.tasks._curves import Cubic, Curve, EllipticArc, Line, quadratic

SVG_NS = "{http://www.w3.org/2000/svg}"
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_COMMANDS = "MmLlHhVvCcSsQqTtAaZz"
_ARGS = {"M": 2, "L": 2, "H": 1, "V": 1, "C": 6, "S": 4, "Q": 4, "T": 2, "A": 7, "Z": 0}
_SKIPPED = {
    "defs", "clipPath", "mask", "symbol", "marker", "pattern", "metadata", "title", "desc",
    "style", "linearGradient", "radialGradient", "filter", "script",
}  # fmt: skip
_REFUSED = {"text", "use", "image", "foreignObject"}
_SHAPES = {"path", "line", "polyline", "polygon", "rect", "circle", "ellipse"}
_CLOSE = 1e-12  # [user units] a segment this short (e.g. Z on its start point) is dropped


class PathError(ValueError):
    """Malformed path data; the message says where in the string."""


class _Scanner:
    """Tokens of an SVG path string, read on demand (arc flags need a one-character read)."""

    def __init__(self, d: str) -> None:
        self.d, self.i = d, 0

    def _skip(self) -> None:
        while self.i < len(self.d) and self.d[self.i] in " \t\r\n,":
            self.i += 1

    def done(self) -> bool:
        self._skip()
        return self.i >= len(self.d)

    def command(self) -> str | None:
        self._skip()
        if self.i < len(self.d) and self.d[self.i] in _COMMANDS:
            self.i += 1
            return self.d[self.i - 1]
        return None

    def has_number(self) -> bool:
        self._skip()
        return self.i < len(self.d) and self.d[self.i] in "+-.0123456789"

    def number(self) -> float:
        self._skip()
        m = _NUMBER.match(self.d, self.i)
        if m is None:
            found = self.d[self.i : self.i + 10] or "the end"
            raise PathError(f"expected a number at character {self.i}, found {found!r}")
        self.i = m.end()
        return float(m.group())

    def flag(self) -> bool:
        self._skip()
        if self.i < len(self.d) and self.d[self.i] in "01":
            self.i += 1
            return self.d[self.i - 1] == "1"
        raise PathError(f"expected an arc flag 0 or 1 at character {self.i}")


def arc_curve(
    p0: Array, p1: Array, *, rx: float, ry: float, phi_deg: float, large: bool, sweep: bool
) -> Curve | None:
    """The SVG endpoint arc as an EllipticArc (SVG 1.1 F.6.5, radii scaled up when too small)."""
    if float(np.hypot(*(p1 - p0))) < _CLOSE:
        return None
    rx, ry = abs(rx), abs(ry)
    if rx < _CLOSE or ry < _CLOSE:
        return Line((p0[0], p0[1]), (p1[0], p1[1]))
    phi = math.radians(phi_deg)
    c, s = math.cos(phi), math.sin(phi)
    dx, dy = (p0 - p1) / 2.0
    x1, y1 = c * dx + s * dy, -s * dx + c * dy
    lam = (x1 / rx) ** 2 + (y1 / ry) ** 2
    if lam > 1.0:
        rx, ry = rx * math.sqrt(lam), ry * math.sqrt(lam)
    num = rx**2 * ry**2 - rx**2 * y1**2 - ry**2 * x1**2
    den = rx**2 * y1**2 + ry**2 * x1**2
    k = math.sqrt(max(num, 0.0) / den) * (-1.0 if large == sweep else 1.0)
    cx1, cy1 = k * rx * y1 / ry, -k * ry * x1 / rx
    center = (c * cx1 - s * cy1 + (p0[0] + p1[0]) / 2, s * cx1 + c * cy1 + (p0[1] + p1[1]) / 2)
    theta0 = math.atan2((y1 - cy1) / ry, (x1 - cx1) / rx)
    theta1 = math.atan2((-y1 - cy1) / ry, (-x1 - cx1) / rx)
    delta = (theta1 - theta0) % (2 * math.pi)
    if not sweep and delta > 0.0:
        delta -= 2 * math.pi
    return EllipticArc(center, (rx * c, rx * s), (-ry * s, ry * c), theta0, delta)


def parse_path(d: str) -> list[list[Curve]]:
    """The subpaths of path data `d` [user units], each a list of curves, short ones dropped."""
    sc = _Scanner(d)
    subpaths: list[list[Curve]] = []
    current: list[Curve] | None = None
    pos = start = np.zeros(2)
    last_cubic: Array | None = None  # the previous command's second control point (for S)
    last_quad: Array | None = None  # the previous command's control point (for T)
    cmd: str | None = None
    while not sc.done():
        new = sc.command()
        if new is None:
            if cmd is None or cmd in "Zz" or not sc.has_number():
                raise PathError(f"expected a command at character {sc.i}, found {d[sc.i]!r}")
            new = {"M": "L", "m": "l"}.get(cmd, cmd)  # implicit repeat; after M it is L
        elif cmd is None and new not in "Mm":
            raise PathError(f"path data must start with M or m, not {new!r}")
        cmd = new
        up, rel = cmd.upper(), cmd.islower()
        if up != "Z" and not sc.has_number():
            raise PathError(f"command {cmd!r} at character {sc.i} has no numbers")
        args = [
            float(sc.flag()) if up == "A" and j in (3, 4) else sc.number() for j in range(_ARGS[up])
        ]
        base = pos if rel else np.zeros(2)

        def pt(x: float, y: float, *, base: Array = base) -> Array:
            out: Array = base + np.array([x, y])
            return out

        curve: Curve | None = None
        quad_ctrl = cubic_ctrl = None
        if up == "M":
            pos = start = pt(*args)
            current = []
            subpaths.append(current)
            continue
        if current is None:  # a command after Z continues from the subpath's start
            current = []
            subpaths.append(current)
        if up == "Z":
            end = start
            current_closed = current
            current = None
            if float(np.hypot(*(end - pos))) >= _CLOSE:
                current_closed.append(Line((pos[0], pos[1]), (end[0], end[1])))
            pos = end
            last_cubic = last_quad = None
            continue
        if up in "LHV":
            if up == "H":
                end = np.array([args[0] + (pos[0] if rel else 0.0), pos[1]])
            elif up == "V":
                end = np.array([pos[0], args[0] + (pos[1] if rel else 0.0)])
            else:
                end = pt(*args)
            if float(np.hypot(*(end - pos))) >= _CLOSE:
                curve = Line((pos[0], pos[1]), (end[0], end[1]))
        elif up in "CS":
            if up == "C":
                c1, c2, end = pt(*args[0:2]), pt(*args[2:4]), pt(*args[4:6])
            else:
                c1 = 2 * pos - last_cubic if last_cubic is not None else pos
                c2, end = pt(*args[0:2]), pt(*args[2:4])
            curve = Cubic((pos[0], pos[1]), (c1[0], c1[1]), (c2[0], c2[1]), (end[0], end[1]))
            cubic_ctrl = c2
        elif up in "QT":
            if up == "Q":
                q, end = pt(*args[0:2]), pt(*args[2:4])
            else:
                q = 2 * pos - last_quad if last_quad is not None else pos
                end = pt(*args[0:2])
            curve = quadratic(pos, q, end)
            quad_ctrl = q
        else:  # A
            end = pt(*args[5:7])
            curve = arc_curve(
                pos,
                end,
                rx=args[0],
                ry=args[1],
                phi_deg=args[2],
                large=args[3] > 0,
                sweep=args[4] > 0,
            )
        if curve is not None and not _degenerate(curve):
            current.extend(curve.split_at_cusps() if isinstance(curve, Cubic) else [curve])
        pos = end
        last_cubic, last_quad = cubic_ctrl, quad_ctrl
    return [sub for sub in subpaths if sub]


def _degenerate(curve: Curve) -> bool:
    """A Bézier whose control points all coincide: a point, not a stroke."""
    if isinstance(curve, Cubic):
        pts = np.array([curve.p0, curve.c1, curve.c2, curve.p1])
        return float(np.ptp(pts, axis=0).max()) < _CLOSE
    return False


_TRANSFORM = re.compile(r"\s*(matrix|translate|scale|rotate|skewX|skewY)\s*\(([^)]*)\)\s*,?")


def parse_transform(text: str) -> Array:
    """The (3, 3) affine matrix of an SVG transform list."""
    M = np.eye(3)
    i = 0
    text = text.strip()
    while i < len(text):
        m = _TRANSFORM.match(text, i)
        if m is None:
            raise PathError(f"cannot read transform {text!r} at character {i}")
        i = m.end()
        kind, v = m.group(1), [float(x) for x in _NUMBER.findall(m.group(2))]
        counts = {"matrix": (6,), "translate": (1, 2), "scale": (1, 2), "rotate": (1, 3)}
        if len(v) not in counts.get(kind, (1,)):
            raise PathError(f"transform {kind}({m.group(2).strip()}) has {len(v)} numbers")
        T = np.eye(3)
        if kind == "matrix":
            T[:2, :] = [[v[0], v[2], v[4]], [v[1], v[3], v[5]]]
        elif kind == "translate":
            T[:2, 2] = [v[0], v[1] if len(v) > 1 else 0.0]
        elif kind == "scale":
            T[0, 0], T[1, 1] = v[0], v[1] if len(v) > 1 else v[0]
        elif kind == "rotate":
            a = math.radians(v[0])
            cx, cy = (v[1], v[2]) if len(v) == 3 else (0.0, 0.0)
            R = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
            T = _translation(cx, cy) @ R @ _translation(-cx, -cy)
        elif kind == "skewX":
            T[0, 1] = math.tan(math.radians(v[0]))
        else:
            T[1, 0] = math.tan(math.radians(v[0]))
        M = M @ T
    return M


def _translation(x: float, y: float) -> Array:
    T = np.eye(3)
    T[:2, 2] = [x, y]
    return T


def _length(el: ET.Element, name: str, default: float | None = None) -> float:
    text = el.get(name)
    if text is None:
        if default is None:
            raise PathError(f"<{_tag(el)}> has no {name!r}")
        return default
    text = text.strip().removesuffix("px")
    try:
        return float(text)
    except ValueError:
        raise PathError(f"<{_tag(el)}> {name}={el.get(name)!r} is not a plain number") from None


def _tag(el: ET.Element) -> str:
    return el.tag.removeprefix(SVG_NS)


def shape_path(el: ET.Element) -> str:
    """The path data of a basic shape element."""
    tag = _tag(el)
    if tag == "path":
        return el.get("d", "")
    if tag == "line":
        x1, y1, x2, y2 = (_length(el, k, 0.0) for k in ("x1", "y1", "x2", "y2"))
        return f"M{x1},{y1} L{x2},{y2}"
    if tag in ("polyline", "polygon"):
        nums = _NUMBER.findall(el.get("points", ""))
        if len(nums) < 4 or len(nums) % 2:
            raise PathError(f"<{tag}> points must hold at least two x,y pairs")
        pairs = " ".join(f"{nums[i]},{nums[i + 1]}" for i in range(0, len(nums), 2))
        return f"M{pairs}" + (" Z" if tag == "polygon" else "")
    if tag in ("circle", "ellipse"):
        cx, cy = _length(el, "cx", 0.0), _length(el, "cy", 0.0)
        if tag == "circle":
            rx = ry = _length(el, "r")
        else:
            rx, ry = _length(el, "rx"), _length(el, "ry")
        return f"M{cx + rx},{cy} A{rx},{ry} 0 0 1 {cx - rx},{cy} A{rx},{ry} 0 0 1 {cx + rx},{cy} Z"
    # rect, rounded when rx or ry is given (each defaults to the other, as SVG says)
    x, y, w, h = (_length(el, "x", 0.0), _length(el, "y", 0.0), _length(el, "width"),
                  _length(el, "height"))  # fmt: skip
    rx_given = _length(el, "rx") if el.get("rx") is not None else None
    ry_given = _length(el, "ry") if el.get("ry") is not None else None
    rx = rx_given if rx_given is not None else (ry_given or 0.0)
    ry = ry_given if ry_given is not None else rx
    rx, ry = min(rx, w / 2), min(ry, h / 2)
    if rx == 0.0 or ry == 0.0:
        return f"M{x},{y} h{w} v{h} h{-w} Z"
    arc = f"a{rx},{ry} 0 0 1"
    return (
        f"M{x + rx},{y} h{w - 2 * rx} {arc} {rx},{ry} v{h - 2 * ry} {arc} {-rx},{ry} "
        f"h{-(w - 2 * rx)} {arc} {-rx},{-ry} v{-(h - 2 * ry)} {arc} {rx},{-ry} Z"
    )


def _hidden(el: ET.Element) -> bool:
    style = el.get("style", "").replace(" ", "")
    return el.get("display") == "none" or "display:none" in style


def _walk(el: ET.Element, M: Array, label: str) -> Iterator[tuple[str, Array, ET.Element]]:
    """(label, accumulated transform, element) of every drawable element under el."""
    for k, child in enumerate(el):
        if not isinstance(child.tag, str) or not child.tag.startswith(SVG_NS):
            continue  # comments, and elements of editor namespaces (sodipodi, inkscape)
        tag = _tag(child)
        here = f"{label}/{tag}[{k}]" + (f"#{child.get('id')}" if child.get("id") else "")
        if tag in _SKIPPED or _hidden(child):
            continue
        if tag in _REFUSED:
            raise PathError(f"{here}: <{tag}> is not supported; convert it to paths")
        T = M @ parse_transform(child.get("transform", ""))
        if tag in _SHAPES:
            yield here, T, child
        else:  # g, svg, a, switch: containers
            yield from _walk(child, T, here)


def read_svg(path: Path) -> list[tuple[str, list[Curve]]]:
    """(label, curves) of every subpath in the file, in SVG user units, transforms applied."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise ConfigError(f"{path}: cannot read the SVG file: {e}") from None
    if root.tag != f"{SVG_NS}svg":
        raise ConfigError(f"{path}: the root element is {root.tag!r}, not an SVG <svg>")
    out: list[tuple[str, list[Curve]]] = []
    try:
        for label, T, el in _walk(root, np.eye(3), ""):
            try:
                subpaths = parse_path(shape_path(el))
            except PathError as e:
                raise PathError(f"{label}: {e}") from None
            for j, sub in enumerate(subpaths):
                curves = [c.transformed(T[:2, :2], T[:2, 2]) for c in sub]
                out.append((f"{label}:{j}" if len(subpaths) > 1 else label, curves))
    except PathError as e:
        raise ConfigError(f"{path}: {e}") from None
    if not out:
        raise ConfigError(f"{path}: no path or shape to draw")
    return out
