"""Reading device settings from parsed cell files: unknown keys refused, frames in their file form.

A frame in a file is either a 4 × 4 matrix (rows, metres) or a table
``{ xyz_mm = [x, y, z], rpy_deg = [roll, pitch, yaw] }`` (``xyz`` in metres, ``rpy`` in radians
also accepted): R = Rz(yaw) · Ry(pitch) · Rx(roll), the fixed-axis roll-pitch-yaw convention.
"""

from __future__ import annotations

import dataclasses
import math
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
    """ConfigError naming `where` if `data` has keys the dataclass `cls` does not."""
    refuse_unknown(data, {f.name for f in dataclasses.fields(cls)}, where)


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
