"""Reading device settings from parsed cell files: unknown keys refused, frames in their file form.

A frame in a file is either a 4 × 4 matrix (rows, metres) or a table
``{ xyz_mm = [x, y, z], rpy_deg = [roll, pitch, yaw] }`` (``xyz`` in metres, ``rpy`` in radians
also accepted): R = Rz(yaw) · Ry(pitch) · Rx(roll), the fixed-axis roll-pitch-yaw convention.
"""

from __future__ import annotations

import collections.abc
import dataclasses
import math
import typing
from collections.abc import Mapping
from typing import Any

import numpy as np

from cellctl.errors import ConfigError
from cellctl.geometry import Array, rotation_from_rpy, transform

_FRAME_KEYS = {"xyz", "xyz_mm", "rpy", "rpy_deg"}


def refuse_unknown(data: Mapping[str, Any], allowed: set[str], where: str) -> None:
    """ConfigError naming `where` if `data` is not a table or has keys outside `allowed`."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a table, got {type(data).__name__}")
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(
            f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}"
        )


def known_fields(cls: type, data: Mapping[str, Any], where: str) -> None:
    """ConfigError naming `where` if `data` has keys the dataclass `cls` does not, or a value
    not of its field's type: a number (finite; a bool is none), a bool, a string, an integer,
    a list of numbers or of strings, a table. (Frames, typed Array, are read by
    `frame_from_mapping`.) TOML would take `plant = "no"` for a string, and Python for true."""
    refuse_unknown(data, {f.name for f in dataclasses.fields(cls)}, where)
    hints = typing.get_type_hints(cls)
    for name, value in data.items():
        problem = _type_problem(hints[name], value)
        if problem:
            raise ConfigError(f"{where}.{name}: {value!r} is not {problem}")


def _type_problem(tp: Any, value: object) -> str:
    """What `value` should have been for the field type `tp`, or "" when it is that."""
    origin = typing.get_origin(tp)
    if tp is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return "" if math.isfinite(value) else "a finite number"
        return "a finite number"
    if tp is int:
        return "" if isinstance(value, int) and not isinstance(value, bool) else "an integer"
    if tp is bool:
        return "" if isinstance(value, bool) else "true or false"
    if tp is str:
        return "" if isinstance(value, str) else "a string"
    if origin is tuple:
        args = typing.get_args(tp)
        item, n = args[0], None if args[-1] is Ellipsis else len(args)
        what = f"a list of {n or 'any number of'} {'numbers' if item is float else 'strings'}"
        if not isinstance(value, list | tuple) or (n is not None and len(value) != n):
            return what
        return what if any(_type_problem(item, v) for v in value) else ""
    if origin in (Mapping, collections.abc.Mapping) or tp is Mapping:
        return "" if isinstance(value, Mapping) else "a table"
    return ""  # frames (Array) and anything else: read by their own functions


def _vector3(value: object, where: str, scale: float) -> Array:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ConfigError(f"{where}: {value!r} is not a list of 3 numbers")
    try:
        v = np.array([float(c) for c in value]) * scale
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: {value!r} is not a list of 3 numbers") from None
    if not np.all(np.isfinite(v)):
        raise ConfigError(f"{where}: {value!r} is not finite")
    return v


def frame_from_mapping(value: object, where: str) -> Array:
    """The (4, 4) transform a file gives as a matrix or an xyz/rpy table."""
    if isinstance(value, np.ndarray) and value.shape == (4, 4):
        return value.astype(float)
    if isinstance(value, list | tuple):
        try:
            X = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: not a 4 x 4 matrix of numbers") from None
        if X.shape != (4, 4) or not np.allclose(X[3], [0, 0, 0, 1]):
            raise ConfigError(f"{where}: not a 4 x 4 homogeneous transform (last row 0 0 0 1)")
        if not np.allclose(X[:3, :3].T @ X[:3, :3], np.eye(3), atol=1e-9):
            raise ConfigError(f"{where}: its rotation part is not orthonormal")
        return X
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: a frame is a 4 x 4 matrix or a table of xyz_mm and rpy_deg")
    refuse_unknown(value, _FRAME_KEYS, where)
    if ("xyz" in value and "xyz_mm" in value) or ("rpy" in value and "rpy_deg" in value):
        raise ConfigError(f"{where}: give xyz or xyz_mm, rpy or rpy_deg, not both")
    xyz = (
        _vector3(value["xyz_mm"], f"{where}.xyz_mm", 1e-3)
        if "xyz_mm" in value
        else _vector3(value.get("xyz", [0, 0, 0]), f"{where}.xyz", 1.0)
    )
    rpy = (
        _vector3(value["rpy_deg"], f"{where}.rpy_deg", math.pi / 180.0)
        if "rpy_deg" in value
        else _vector3(value.get("rpy", [0, 0, 0]), f"{where}.rpy", 1.0)
    )
    return transform(rotation_from_rpy(*rpy), xyz)


def frame_to_list(X: Array) -> list[list[float]]:
    """A transform as nested lists, for JSON."""
    return [[float(c) for c in row] for row in np.asarray(X)]
