"""Meshes named by a robot file: read from STL and OBJ, checked where the robot file is read, drawn
by the viewer in place of the body's solids, carried into the URDF. (In a browser:
test_viewer_browser.py.)"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from tests.ports import free_port_block
from tests.robot_toml import dump_robot
from tests.view.meshes import (
    ROBOT_FILE,
    box,
    robot_with_meshes,
    write_ascii_stl,
    write_binary_stl,
    write_obj,
)

from cellctl.bus.config import BusConfig
from cellctl.errors import ConfigError
from cellctl.robots import load_arm
from cellctl.view import start_viewer
from cellctl.view._arm_model import arm_meshes, arm_solids
from cellctl.view._mesh import read_mesh

BOX = box((0, 0, 0), (2, 3, 5))


def _triangles(vertices: np.ndarray, faces: np.ndarray) -> set[tuple[float, ...]]:
    """Each triangle as its corners, rotated to start at the smallest (winding kept)."""
    out = set()
    for face in faces:
        corners = [tuple(float(c) for c in vertices[i]) for i in face]
        k = corners.index(min(corners))
        out.add(tuple(c for corner in corners[k:] + corners[:k] for c in corner))
    return out


def test_binary_and_ascii_stl_and_obj_give_the_same_triangles(tmp_path: Path) -> None:
    expected = _triangles(BOX.reshape(-1, 3), np.arange(36).reshape(12, 3))
    binary = read_mesh(write_binary_stl(tmp_path / "b.stl", BOX))
    ascii_ = read_mesh(write_ascii_stl(tmp_path / "a.STL", BOX))
    corners = np.array([[x, y, z] for x in (0, 2) for y in (0, 3) for z in (0, 5)], dtype=float)
    quads = [[1, 3, 4, 2], [5, 6, 8, 7], [1, 2, 6, 5], [3, 7, 8, 4], [1, 5, 7, 3], [2, 4, 8, 6]]
    obj = read_mesh(write_obj(tmp_path / "o.obj", corners, quads))
    padded = tmp_path / "padded.stl"  # some writers leave bytes after the last triangle
    padded.write_bytes(b"binary".ljust(80) + (tmp_path / "b.stl").read_bytes()[80:] + b"\0" * 7)
    for vertices, faces in (binary, ascii_, read_mesh(padded)):
        assert len(vertices) == 8, "an STL's shared corners are merged"
        assert _triangles(vertices, faces) == expected
    vertices, faces = obj
    assert len(faces) == 12  # quads fanned into two triangles each
    assert {tuple(sorted(map(tuple, vertices[f]))) for f in faces} == {
        tuple(sorted(map(tuple, t))) for t in BOX
    }
    assert binary[0].dtype == np.float32 and binary[1].dtype == np.uint32


@pytest.mark.parametrize(
    ("name", "content", "why"),
    [
        ("cut.stl", b"\0" * 80 + b"\x0c\0\0\0" + b"\0" * 100, "neither a binary STL"),
        ("empty.stl", b"solid empty".ljust(80) + b"\0\0\0\0", "a binary STL of no triangles"),
        ("four.stl", b"solid x\n" + b"vertex 0 0 0\n" * 4 + b"endsolid\n", "4 vertices"),
        ("word.stl", b"solid x\nvertex 0 0 zero\nvertex 0 0 0\nvertex 1 0 0\n", "not three"),
        ("nan.stl", b"solid x\nvertex nan 0 0\nvertex 0 1 0\nvertex 1 0 0\n", "not finite"),
        ("far.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "line 4: vertex 9"),
        ("flat.obj", b"v 0 0 0\nv 1 0 0\nf 1 2\n", "line 3: a face needs three"),
        ("short.obj", b"v 0 0\n", "line 1"),
        ("none.obj", b"v 0 0 0\n", "no faces"),
        ("mesh.ply", b"ply\n", "not a mesh format"),
    ],
)
def test_a_file_that_is_no_mesh_is_refused_naming_it_and_why(
    tmp_path: Path, name: str, content: bytes, why: str
) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=re.escape(why)) as info:
        read_mesh(path)
    assert str(path) in str(info.value)


def test_a_robot_file_names_its_meshes_relative_to_itself(tmp_path: Path) -> None:
    path = robot_with_meshes(tmp_path / "robot", xyz=[0.0, 0.01, 0.0], rpy=[0.0, 0.0, 90.0])
    description = load_arm(path).description
    assert description.base_visual is not None
    assert description.base_visual.mesh == tmp_path / "robot" / "meshes" / "base.stl"
    upper_arm = description.joints[1].visual
    assert upper_arm is not None and upper_arm.scale == 0.001
    assert upper_arm.xyz == (0.0, 0.01, 0.0) and upper_arm.color is None
    assert upper_arm.rpy == (0.0, 0.0, 90.0)  # the shipped file's angles are in radians


def _meshed_copy(tmp_path: Path, visual: Any, where: str = "joint") -> Path:
    data = tomllib.loads(ROBOT_FILE.read_text(encoding="utf-8"))
    write_binary_stl(tmp_path / "arm.stl", BOX)
    if where == "joint":
        data["joint"][2]["link"]["visual"] = visual
    else:
        data["base"] = visual
    path = tmp_path / "robot.toml"
    path.write_text(dump_robot(data), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("visual", "where", "field", "why"),
    [
        ({"mesh": "gone.stl"}, "joint", r"joint\[2\]\.link\.visual\.mesh", "no such file"),
        ({"mesh": "arm.stl", "size": 2}, "joint", r"joint\[2\]\.link\.visual\.size", "unknown"),
        ({"scale": 0.001}, "joint", r"joint\[2\]\.link\.visual\.mesh", "missing"),
        ({"mesh": "arm.dae"}, "joint", r"visual\.mesh", "not a mesh format"),
        ({"mesh": "arm.stl", "scale": 0.0}, "joint", r"visual\.scale", "> 0"),
        ({"mesh": "arm.stl", "xyz": [0, 0]}, "joint", r"visual\.xyz", "3 numbers"),
        ({"mesh": "arm.stl", "color": [0, 300, 0]}, "joint", r"visual\.color", "0–255"),
        ({"mesh": "arm.stl", "color": [0.5, 1, 0]}, "joint", r"visual\.color", "0–255"),
        ({"visual": {"mesh": "gone.stl"}}, "base", r"base\.visual\.mesh", "no such file"),
        ({"visual": {"mesh": "arm.stl"}, "mass": 3}, "base", r"'base'", "only 'visual'"),
    ],
)
def test_a_malformed_visual_names_the_file_and_the_field(
    tmp_path: Path, visual: Any, where: str, field: str, why: str
) -> None:
    path = _meshed_copy(tmp_path, visual, where)
    with pytest.raises(ConfigError, match=field) as info:
        load_arm(path)
    assert str(path) in str(info.value) and why in str(info.value), info.value


def test_a_body_with_a_mesh_is_drawn_by_it_alone(tmp_path: Path) -> None:
    plain = load_arm("crs-a255").description
    assert arm_meshes(plain) == []
    every = load_arm(robot_with_meshes(tmp_path / "every")).description
    parts = arm_meshes(every)
    links = [(i, "link") for i in range(1, 6)]
    assert [(p.frame, p.role) for p in parts] == [(0, "column"), *links]
    assert [s.role for s in arm_solids(every)] == ["tool"]  # only the tool point's sphere stays
    upper_arm = load_arm(_meshed_copy(tmp_path, {"mesh": "arm.stl", "rpy": [0, 0, 1.5]}))
    solids = arm_solids(upper_arm.description)
    assert not [s for s in solids if s.frame == 3]  # joint 3's link (frame 3) is the mesh
    assert len(solids) == len(arm_solids(plain)) - 2  # its link cylinder and its housing
    (part,) = arm_meshes(upper_arm.description)
    np.testing.assert_allclose(part.wxyz, (np.cos(0.75), 0, 0, np.sin(0.75)), atol=1e-12)


def test_the_urdf_carries_the_meshes(tmp_path: Path) -> None:
    import pinocchio as pin

    arm = load_arm(robot_with_meshes(tmp_path))
    urdf = arm.urdf()
    assert urdf.count("<visual>") == 6
    assert (tmp_path / "meshes" / "arm.stl").resolve().as_uri() in urdf
    assert 'scale="0.001 0.001 0.001"' in urdf
    assert pin.buildModelFromXML(urdf).nq == 5


def test_the_viewer_reads_the_meshes_and_refuses_a_broken_one(tmp_path: Path) -> None:
    path = robot_with_meshes(tmp_path)

    def start() -> None:
        bus = BusConfig.connector(free_port_block(1))
        start_viewer(bus, "meshes", port=free_port_block(1), robot=path).close()

    start()
    (tmp_path / "meshes" / "arm.stl").write_bytes(b"not a mesh")
    with pytest.raises(ConfigError, match=re.escape(str(tmp_path / "meshes" / "arm.stl"))):
        start()
