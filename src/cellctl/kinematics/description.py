"""The robot description file (robots/*.toml): its schema as frozen dataclasses, and the loader.

Every value is SI inside. A file may set `length_unit` ("m", "mm", "in") and `angle_unit`
("rad", "deg") at its top; the loader converts every length (DH, centre of mass, base column;
link inertias as length²), angle and joint limit at this edge.

A body may name a mesh for the viewer to draw instead of its simple solids: the base in
`[base.visual]`, the link joint i moves in that joint's `[joint.link.visual]`:

    [joint.link.visual]
    mesh = "meshes/upper_arm.stl"   # STL (binary or ASCII) or OBJ, relative to the robot file
    scale = 0.001                   # [m] per mesh unit (here a mesh drawn in mm); default 1
    xyz = [0.0, 0.0, 0.0]           # [length_unit] the mesh's origin in the body's DH frame
    rpy = [0.0, 0.0, 0.0]           # [angle_unit] its rotation there, R = Rz(y)·Ry(p)·Rx(r)
    color = [232, 118, 26]          # [0–255] optional; the viewer's own colour otherwise

The file must exist when the robot file is read; its contents are read by the viewer.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cellctl.effects import BANK_KINDS, effect_from_dict
from cellctl.errors import ConfigError
from cellctl.tomlfile import read_toml

LENGTH_UNITS = {"m": 1.0, "mm": 1e-3, "in": 0.0254}  # [m] per unit
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}  # [rad] per unit


@dataclass(frozen=True)
class LinkInertial:
    """The rigid body a joint moves, expressed in that joint's DH frame."""

    mass: float  # [kg]
    com: tuple[float, float, float]  # [m] centre of mass in the DH frame
    inertia: tuple[
        float, float, float, float, float, float
    ]  # [kg·m²] Ixx Iyy Izz Ixy Ixz Iyz at com


@dataclass(frozen=True)
class Visual:
    """A mesh drawn for a body, fixed in the body's frame (B for the base, DH frame i for the
    link joint i moves)."""

    mesh: Path  # the mesh file, STL or OBJ
    scale: float  # [m] per mesh unit
    xyz: tuple[float, float, float]  # [m] the mesh's origin in the body's frame
    rpy: tuple[float, float, float]  # [rad] its orientation there: R = Rz(yaw)·Ry(pitch)·Rx(roll)
    color: tuple[int, int, int] | None  # RGB 0–255; None: the viewer's colour for the body


MESH_SUFFIXES = (".stl", ".obj")
_VISUAL_KEYS = ("mesh", "scale", "xyz", "rpy", "color")


@dataclass(frozen=True)
class JointSpec:
    """One row of the modified DH table plus the joint's drive."""

    name: str
    alpha: float  # [rad] α_{i−1}
    a: float  # [m] a_{i−1}
    d: float  # [m] d_i
    lower: float  # [rad]
    upper: float  # [rad]
    max_velocity: float  # [rad/s]
    max_acceleration: float  # [rad/s²]
    max_jerk: float  # [rad/s³]
    continuous_torque: float  # [N·m] joint side
    max_torque: float  # [N·m] joint side, peak
    gear_ratio: float  # [-] motor turns per joint turn
    rotor_inertia: float  # [kg·m²] motor side
    encoder_counts: int  # [counts/motor rev]
    friction: tuple[Mapping[str, Any], ...]  # effect tables of shared/plant-model.md, joint side
    link: LinkInertial
    visual: Visual | None = None  # the link's mesh, if the file names one

    @property
    def armature(self) -> float:
        """Rotor inertia reflected to the joint [kg·m²]: J_rotor · N²."""
        return self.rotor_inertia * self.gear_ratio**2

    @property
    def encoder_resolution(self) -> float:
        """One encoder count at the joint [rad]."""
        return 2.0 * math.pi / (self.encoder_counts * self.gear_ratio)


@dataclass(frozen=True)
class BaseColumn:
    """The cylinder about the base z axis that the tool cannot enter."""

    radius: float  # [m]
    height: float  # [m] from z = 0 up


@dataclass(frozen=True)
class ArmDescription:
    """A whole robot file, validated."""

    name: str
    description: str
    joints: tuple[JointSpec, ...]
    base_column: BaseColumn
    source: str  # the file it came from, for messages
    base_visual: Visual | None = None  # the base's mesh, if the file names one


_JOINT_FLOATS = (
    "max_velocity",
    "max_acceleration",
    "max_jerk",
    "continuous_torque",
    "max_torque",
    "gear_ratio",
    "rotor_inertia",
)


_TOP_KEYS = ("name", "description", "length_unit", "angle_unit", "joint", "base_column", "base")
_JOINT_KEYS = (
    *("name", "alpha", "a", "d", "lower", "upper", "encoder_counts", "friction", "link"),
    *_JOINT_FLOATS,
)
_LINK_KEYS = ("mass", "com", "inertia", "visual")
_COLUMN_KEYS = ("radius", "height")


class _Reader:
    """Pulls typed fields out of a TOML table; every error names the file and the field."""

    def __init__(self, source: str, table: Mapping[str, Any], where: str) -> None:
        self.source, self.table, self.where = source, table, where

    def fail(self, field: str, why: str) -> ConfigError:
        place = f"{self.where}.{field}" if self.where else field
        return ConfigError(f"{self.source}: field '{place}': {why}")

    def known_keys(self, keys: tuple[str, ...]) -> None:
        """Refuse a key the table should not have: a misspelt one would silently fall back
        on a default (a length unit, say), or leave a value unread."""
        for key in self.table:
            if key not in keys:
                near = difflib.get_close_matches(key, keys, n=1)
                hint = f" (did you mean '{near[0]}'?)" if near else f"; valid: {', '.join(keys)}"
                raise self.fail(key, f"unknown key{hint}")

    def number(self, field: str, *, positive: bool = False, nonneg: bool = False) -> float:
        if field not in self.table:
            raise self.fail(field, "missing")
        value = self.table[field]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(field, f"expected a number, got {value!r}")
        if not math.isfinite(value):
            raise self.fail(field, f"must be finite, got {value!r}")
        if positive and value <= 0:
            raise self.fail(field, f"must be > 0, got {value!r}")
        if nonneg and value < 0:
            raise self.fail(field, f"must be ≥ 0, got {value!r}")
        return float(value)

    def vector(self, field: str, length: int) -> tuple[float, ...]:
        value = self.table.get(field)
        if not isinstance(value, list) or len(value) != length:
            raise self.fail(field, f"expected a list of {length} numbers, got {value!r}")
        return tuple(
            _Reader(self.source, {"v": v}, f"{self.where}.{field}").number("v") for v in value
        )

    def string(self, field: str, default: str | None = None) -> str:
        value = self.table.get(field, default)
        if not isinstance(value, str):
            raise self.fail(field, f"expected a string, got {value!r}")
        return value

    def table_of(self, field: str) -> Mapping[str, Any]:
        value = self.table.get(field)
        if not isinstance(value, dict):
            raise self.fail(field, "missing table")
        return value

    def choice(self, field: str, choices: Mapping[str, float], default: str) -> float:
        key = self.string(field, default)
        if key not in choices:
            raise self.fail(field, f"unknown unit {key!r}; valid: {', '.join(choices)}")
        return choices[key]


def _visual(source: str, table: Any, where: str, m: float, rad: float) -> Visual:
    """A `visual` table; its mesh path relative to the robot file, lengths by m, angles by rad."""
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: field '{where}': expected a table, got {table!r}")
    r = _Reader(source, table, where)
    unknown = sorted(set(table) - set(_VISUAL_KEYS))
    if unknown:
        raise r.fail(unknown[0], f"unknown key; a visual has {', '.join(_VISUAL_KEYS)}")
    if "mesh" not in table:
        raise r.fail("mesh", "missing")
    mesh = Path(source).parent / r.string("mesh")
    if mesh.suffix.lower() not in MESH_SUFFIXES:
        formats = ", ".join(MESH_SUFFIXES)
        raise r.fail("mesh", f"{mesh.name}: not a mesh format read here ({formats})")
    if not mesh.is_file():
        raise r.fail("mesh", f"no such file: {mesh}")
    scale = r.number("scale", positive=True) if "scale" in table else 1.0
    xyz = tuple(m * v for v in r.vector("xyz", 3)) if "xyz" in table else (0.0, 0.0, 0.0)
    rpy = tuple(rad * v for v in r.vector("rpy", 3)) if "rpy" in table else (0.0, 0.0, 0.0)
    color = None
    if "color" in table:
        rgb = r.vector("color", 3)
        if not all(c == int(c) and 0 <= c <= 255 for c in rgb):
            raise r.fail("color", f"expected three integers 0–255, got {table['color']!r}")
        color = tuple(int(c) for c in rgb)
    return Visual(mesh, scale, xyz, rpy, color)  # type: ignore[arg-type]


def _check_friction(tables: list[dict[str, Any]], where: str) -> None:
    """Each friction table is an effect the joints' friction bank takes, with valid parameters
    (checked here, when the file is read: before, only a plant built from it refused them)."""
    for k, table in enumerate(tables):
        effect = effect_from_dict(dict(table), f"{where}[{k}]")
        if effect.kind not in BANK_KINDS:
            raise ConfigError(
                f"{where}[{k}]: {effect.kind!r} is no joint friction; one of "
                f"{', '.join(sorted(BANK_KINDS))}"
            )


def _unphysical_inertia(inertia: tuple[float, ...]) -> str:
    """Why the inertia about the centre of mass cannot be a body's, or "": its principal
    moments must be ≥ 0 and each at most the sum of the other two (the triangle inequality:
    a body's mass lies at distances from all three axes)."""
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    moments = np.linalg.eigvalsh(tensor)
    slack = 1e-9 * max(float(np.max(np.abs(moments))), 1e-12)
    if moments[0] < -slack:
        return f"not positive semidefinite (principal moments {np.round(moments, 6).tolist()})"
    if moments[2] > moments[0] + moments[1] + slack:
        return (
            f"principal moments {np.round(moments, 6).tolist()} break the triangle inequality "
            "(the largest is more than the other two together): no body has them"
        )
    return ""


def _joint(source: str, table: Mapping[str, Any], i: int, m: float, rad: float) -> JointSpec:
    """One [[joint]]; lengths (DH, centre of mass) scale by m, angles by rad, to SI."""
    r = _Reader(source, table, f"joint[{i}]")
    r.known_keys(_JOINT_KEYS)
    lower, upper = r.number("lower") * rad, r.number("upper") * rad
    if not lower < upper:
        raise r.fail("upper", f"must exceed lower ({lower:.6g} rad), got {upper:.6g} rad")
    if upper - lower > 2.0 * math.pi + 1e-9:
        # The IK keeps one representative per joint angle; a wider range would need aliases.
        raise r.fail("upper", "joint ranges wider than 2π are not supported by the analytic IK")
    counts = r.number("encoder_counts", positive=True)
    if counts != int(counts):
        raise r.fail("encoder_counts", f"must be an integer, got {counts!r}")
    friction = table.get("friction", [])
    if not isinstance(friction, list) or not all(isinstance(e, dict) for e in friction):
        raise r.fail(
            "friction", "expected a list of effect tables like { kind = 'viscous', b = 0.4 }"
        )
    _check_friction(friction, f"{source}: joint[{i}].friction")
    link_table = r.table_of("link")
    lr = _Reader(source, link_table, f"joint[{i}].link")
    lr.known_keys(_LINK_KEYS)
    inertia = tuple(m * m * x for x in lr.vector("inertia", 6))  # [kg·m²]: length squared
    if min(inertia[:3]) < 0:
        raise lr.fail("inertia", "principal moments Ixx, Iyy, Izz must be ≥ 0")
    why = _unphysical_inertia(inertia)
    if why:
        raise lr.fail("inertia", why)
    link = LinkInertial(
        mass=lr.number("mass", positive=True),
        com=tuple(m * c for c in lr.vector("com", 3)),  # type: ignore[arg-type]
        inertia=inertia,  # type: ignore[arg-type]
    )
    floats = {f: r.number(f, positive=f != "rotor_inertia", nonneg=True) for f in _JOINT_FLOATS}
    return JointSpec(
        name=r.string("name"),
        alpha=r.number("alpha") * rad,
        a=r.number("a") * m,
        d=r.number("d") * m,
        lower=lower,
        upper=upper,
        encoder_counts=int(counts),
        friction=tuple(friction),
        link=link,
        visual=(
            _visual(source, link_table["visual"], f"joint[{i}].link.visual", m, rad)
            if "visual" in link_table
            else None
        ),
        **floats,
    )


def parse_description(data: Mapping[str, Any], source: str) -> ArmDescription:
    """Validate a parsed robot table; `source` names it in errors."""
    r = _Reader(source, data, "")
    r.known_keys(_TOP_KEYS)
    m = r.choice("length_unit", LENGTH_UNITS, "m")
    rad = r.choice("angle_unit", ANGLE_UNITS, "rad")
    rows = data.get("joint")
    if not isinstance(rows, list) or not rows or not all(isinstance(row, dict) for row in rows):
        raise r.fail("joint", "expected one [[joint]] table per joint")
    joints = tuple(_joint(source, row, i, m, rad) for i, row in enumerate(rows))
    names = [j.name for j in joints]
    for i, name in enumerate(names):
        if name in names[:i]:
            first = names.index(name)
            raise r.fail(f"joint[{i}].name", f"{name!r} is joint[{first}]'s name too")
    col = _Reader(source, r.table_of("base_column"), "base_column")
    col.known_keys(_COLUMN_KEYS)
    return ArmDescription(
        name=r.string("name"),
        description=r.string("description", ""),
        joints=joints,
        base_column=BaseColumn(m * col.number("radius", nonneg=True), m * col.number("height")),
        source=source,
        base_visual=_base_visual(source, data, m, rad),
    )


def _base_visual(source: str, data: Mapping[str, Any], m: float, rad: float) -> Visual | None:
    base = data.get("base")
    if base is None:
        return None
    r = _Reader(source, data, "")
    if not isinstance(base, dict) or set(base) - {"visual"}:
        raise r.fail("base", f"expected a table holding only 'visual', got {base!r}")
    return _visual(source, base["visual"], "base.visual", m, rad) if "visual" in base else None


def load_description(path: Path) -> ArmDescription:
    """Read and validate a robot file."""
    _, data = read_toml(path, "robot file")
    return parse_description(data, str(path))
