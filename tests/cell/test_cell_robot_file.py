"""A cell's robot file: a name under robots/, or a path relative to the cell file (as its task
is), read when the cell is, so that a bad one is refused naming the cell's field before any
process starts."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from tests.view.meshes import robot_with_meshes

from cellctl.cell.config import load_cell
from cellctl.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
CELL = ROOT / "cells" / "fixtureless.toml"


def _cell_naming(folder: Path, robot: object) -> Path:
    """The default cell, in `folder`, its task by absolute path and its robot as given."""
    text = CELL.read_text(encoding="utf-8")
    text = text.replace('task = "tasks/ellipse.toml"', f'task = "{CELL.parent}/tasks/ellipse.toml"')
    text = text.replace('robot = "crs-a255"', f"robot = {robot}")
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "cell.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_robot_file_is_found_beside_the_cell_whatever_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    robot = robot_with_meshes(tmp_path / "cell" / "arms")
    cell_file = _cell_naming(tmp_path / "cell", '"arms/meshed-robot.toml"')
    monkeypatch.chdir(tmp_path)  # not the cell's folder: the path is the cell file's
    cell = load_cell(cell_file)
    assert cell.arm is not None
    assert cell.arm.device_config("robot")["robot"] == str(robot)  # absolute, for every process


def test_a_robot_name_stays_a_name() -> None:
    cell = load_cell(CELL)
    assert cell.arm is not None and cell.arm.device_config("robot")["robot"] == "crs-a255"


@pytest.mark.parametrize(
    ("robot", "why"),
    [
        ('"arms/none.toml"', "cannot read the robot file"),
        ('"no-such-arm"', "no robot named 'no-such-arm'"),
        ("7", "expected a robot name or a robot file, got 7"),
    ],
)
def test_a_robot_that_cannot_be_read_is_refused_naming_the_cells_field(
    tmp_path: Path, robot: str, why: str
) -> None:
    cell_file = _cell_naming(tmp_path, robot)
    with pytest.raises(ConfigError, match=re.escape(why)) as info:
        load_cell(cell_file)
    assert f"{cell_file} [robot].robot" in str(info.value)


def test_a_robot_file_with_a_missing_mesh_is_refused_naming_both_fields(tmp_path: Path) -> None:
    robot_with_meshes(tmp_path / "arms")
    (tmp_path / "arms" / "meshes" / "wrist.stl").unlink()
    cell_file = _cell_naming(tmp_path, '"arms/meshed-robot.toml"')
    with pytest.raises(ConfigError, match=r"\[robot\]\.robot: .*joint\[3\]\.link\.visual\.mesh"):
        load_cell(cell_file)
