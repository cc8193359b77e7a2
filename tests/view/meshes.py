"""Mesh files for the tests, written out by hand, and a copy of the shipped robot file that
names them."""

from __future__ import annotations

import struct
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
from tests.robot_toml import dump_robot

ROBOT_FILE = Path(__file__).resolve().parents[2] / "robots" / "crs-a255.toml"

# A unit cube's 12 triangles, outward (counter-clockwise seen from outside).
CUBE_CORNERS = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
CUBE_FACES = np.array(
    [
        [0, 2, 3], [0, 3, 1],  # x = 0
        [4, 5, 7], [4, 7, 6],  # x = 1
        [0, 1, 5], [0, 5, 4],  # y = 0
        [2, 6, 7], [2, 7, 3],  # y = 1
        [0, 4, 6], [0, 6, 2],  # z = 0
        [1, 3, 7], [1, 7, 5],  # z = 1
    ]
)  # fmt: skip


def box(lower: tuple[float, float, float], upper: tuple[float, float, float]) -> np.ndarray:
    """(12, 3, 3): the triangles of the box between two corners."""
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    return (lo + CUBE_CORNERS * (hi - lo))[CUBE_FACES]


def sphere(triangles: int, radius: float, centre: tuple[float, float, float]) -> np.ndarray:
    """(≈ triangles, 3, 3): a latitude-longitude sphere of about that many triangles."""
    n = max(2, int(np.sqrt(triangles / 2)))
    theta, phi = np.meshgrid(np.linspace(0, np.pi, n + 1), np.linspace(0, 2 * np.pi, n + 1))
    P = radius * np.stack(
        [np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1
    ) + np.asarray(centre)
    a, b, c, d = P[:-1, :-1], P[1:, :-1], P[1:, 1:], P[:-1, 1:]
    quads = [np.stack(corners, axis=-2).reshape(-1, 3, 3) for corners in ((a, b, c), (a, c, d))]
    return np.concatenate(quads)


def write_binary_stl(path: Path, triangles: np.ndarray) -> Path:
    records = [struct.pack("<12fH", *np.zeros(3), *t.ravel(), 0) for t in triangles]
    header = b"solid-looking header".ljust(80)  # binary STLs may begin "solid" too
    path.write_bytes(header + struct.pack("<I", len(records)) + b"".join(records))
    return path


def write_ascii_stl(path: Path, triangles: np.ndarray) -> Path:
    lines = ["solid box"]
    for t in triangles:
        lines += ["  facet normal 0 0 0", "    outer loop"]
        lines += [f"      vertex {x:.9g} {y:.9g} {z:.9g}" for x, y, z in t]
        lines += ["    endloop", "  endfacet"]
    path.write_text("\n".join([*lines, "endsolid box"]) + "\n")
    return path


def write_obj(path: Path, vertices: np.ndarray, quads: list[list[int]]) -> Path:
    """Vertices, and faces of four 1-based corners given as "i/t/n" (an OBJ with textures)."""
    lines = ["# a box", "o box"] + [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    lines += ["f " + " ".join(f"{i}/1/1" for i in quad) for quad in quads]
    path.write_text("\n".join(lines) + "\n")
    return path


def robot_with_meshes(folder: Path, triangles: int = 0, **visual: Any) -> Path:
    """The shipped robot file with a mesh (in mm) for the base and for every link, the file and
    meshes in `folder`: boxes along the links (frame i's x axis for the arm links), or with
    `triangles`, a sphere of about that many triangles for each link."""
    data = tomllib.loads(ROBOT_FILE.read_text(encoding="utf-8"))
    meshes = folder / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    write_binary_stl(meshes / "base.stl", box((-60, -60, 0), (60, 60, 254)))
    write_binary_stl(meshes / "turret.stl", box((-50, -50, -40), (50, 50, 40)))
    write_binary_stl(meshes / "arm.stl", box((0, -25, -25), (254, 25, 25)))
    write_binary_stl(meshes / "wrist.stl", box((-15, -15, -15), (15, 15, 60)))
    names = ("turret", "arm", "arm", "wrist", "wrist")
    if triangles:
        write_binary_stl(meshes / "sphere.stl", sphere(triangles, 60.0, (120.0, 0.0, 0.0)))
        names = ("sphere",) * 5
    data["base"] = {"visual": {"mesh": "meshes/base.stl", "scale": 0.001, **visual}}
    for joint, mesh in zip(data["joint"], names, strict=True):
        joint["link"]["visual"] = {"mesh": f"meshes/{mesh}.stl", "scale": 0.001, **visual}
    path = folder / "meshed-robot.toml"
    path.write_text(dump_robot(data), encoding="utf-8")
    return path
