"""Robot description files: every shipped one loads; malformed copies fail naming file and field."""

from __future__ import annotations

import copy
import math
import re
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from tests.robot_toml import dump_robot

from cellctl.errors import ConfigError
from cellctl.robots import ROBOTS_DIR, load_arm

from .helpers import DEG, INCH, SEED_DH_IN_DEG, dh_fk

REPO_ROBOTS = Path(__file__).resolve().parents[2] / "robots"
ROBOT_FILES = sorted(REPO_ROBOTS.rglob("*.toml"))
SEED_FILE = REPO_ROBOTS / "crs-a255.toml"


@pytest.fixture(scope="module")
def seed_data() -> dict[str, Any]:
    data = tomllib.loads(SEED_FILE.read_text(encoding="utf-8"))
    assert tomllib.loads(dump_robot(data)) == data, "the test's TOML writer does not round-trip"
    return data


# ----------------------------------------------------------------------------- shipped files


def test_robots_folder_is_the_one_load_arm_uses():
    assert ROBOTS_DIR.resolve() == REPO_ROBOTS.resolve()
    assert SEED_FILE in ROBOT_FILES


@pytest.mark.parametrize("path", ROBOT_FILES, ids=lambda p: p.name)
def test_every_robot_file_loads(path):
    arm = load_arm(path)
    assert arm.name
    assert arm.lower.shape == arm.upper.shape == (5,)
    assert np.all(arm.lower < arm.upper)
    q = 0.5 * (arm.lower + arm.upper)
    assert np.all(np.isfinite(arm.fk(q)))
    assert arm.model.nq == 5
    assert "<robot" in arm.urdf()
    if path.parent == REPO_ROBOTS:
        assert load_arm(path.stem).name == arm.name  # loadable by name too


def test_unknown_robot_name_lists_the_known_ones():
    with pytest.raises(ConfigError, match="crs-a255"):
        load_arm("no-such-robot")


def test_missing_file_is_a_config_error(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ConfigError, match=re.escape(str(path))):
        load_arm(path)


def test_seed_table_in_inches_and_degrees_gives_the_same_arm(seed_data, tmp_path):
    """length_unit = "in", angle_unit = "deg" with the seed's numbers as printed."""
    data = copy.deepcopy(seed_data)
    data = {"length_unit": "in", "angle_unit": "deg", **data}
    for joint, (alpha, a, d) in zip(data["joint"], SEED_DH_IN_DEG, strict=True):
        joint["alpha"], joint["a"], joint["d"] = alpha, a, d
        joint["lower"] = joint["lower"] / DEG
        joint["upper"] = joint["upper"] / DEG
    path = tmp_path / "crs-a255-inches.toml"
    path.write_text(dump_robot(data), encoding="utf-8")
    inches, metres = load_arm(path), load_arm(SEED_FILE)
    g = inches.geometry
    assert (g.d1, g.a2, g.a3, g.d5) == pytest.approx(
        (10 * INCH, 10 * INCH, 10 * INCH, 2 * INCH), abs=1e-15
    )
    np.testing.assert_allclose(inches.lower, metres.lower, rtol=0, atol=1e-12)
    np.testing.assert_allclose(inches.upper, metres.upper, rtol=0, atol=1e-12)
    rng = np.random.default_rng(61)
    q = rng.uniform(metres.lower, metres.upper, size=(200, 5))
    np.testing.assert_allclose(inches.fk(q), metres.fk(q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(inches.fk(q[0]), dh_fk(q[0]), rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- malformed copies


def _set(path: tuple, value: Any) -> Callable[[dict], None]:
    def edit(data: dict) -> None:
        node = data
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return edit


def _delete(path: tuple) -> Callable[[dict], None]:
    def edit(data: dict) -> None:
        node = data
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]

    return edit


def _prepend(key: str, value: Any) -> Callable[[dict], None]:
    def edit(data: dict) -> None:
        items = list(data.items())
        data.clear()
        data[key] = value
        data.update(items)

    return edit


def _drop_last_joint(data: dict) -> None:
    data["joint"].pop()


MALFORMED = [
    # (id, edit, the field the message must name)
    ("missing-d1", _delete(("joint", 0, "d")), r"joint\[0\]\.d"),
    ("missing-name", _delete(("joint", 3, "name")), r"joint\[3\]\.name"),
    ("missing-gear-ratio", _delete(("joint", 2, "gear_ratio")), r"joint\[2\]\.gear_ratio"),
    ("missing-link", _delete(("joint", 1, "link")), r"joint\[1\]\.link"),
    ("missing-base-column", _delete(("base_column",)), r"base_column"),
    ("missing-robot-name", _delete(("name",)), r"\bname\b"),
    ("string-a2", _set(("joint", 2, "a"), "ten"), r"joint\[2\]\.a"),
    ("bool-a3", _set(("joint", 3, "a"), True), r"joint\[3\]\.a"),
    ("list-lower", _set(("joint", 0, "lower"), [1.0]), r"joint\[0\]\.lower"),
    ("string-mass", _set(("joint", 4, "link", "mass"), "light"), r"joint\[4\]\.link\.mass"),
    (
        "short-inertia",
        _set(("joint", 1, "link", "inertia"), [1.0, 1.0, 1.0]),
        r"joint\[1\]\.link\.inertia",
    ),
    ("nan-d5", _set(("joint", 4, "d"), math.nan), r"joint\[4\]\.d"),
    ("unknown-length-unit", _prepend("length_unit", "furlong"), r"length_unit"),
    ("unknown-angle-unit", _prepend("angle_unit", "grad"), r"angle_unit"),
    ("lower-above-upper", _set(("joint", 2, "lower"), 2.5), r"joint\[2\]\.(lower|upper)"),
    ("lower-equals-upper", _set(("joint", 3, "upper"), -1.9199), r"joint\[3\]\.(lower|upper)"),
    ("range-over-a-turn", _set(("joint", 4, "upper"), 4.0), r"joint\[4\]\.(lower|upper)"),
    ("alpha1-plus-90", _set(("joint", 1, "alpha"), math.pi / 2), r"joint\[1\]\.alpha"),
    ("alpha4-zero", _set(("joint", 4, "alpha"), 0.0), r"joint\[4\]\.alpha"),
    ("alpha2-nonzero", _set(("joint", 2, "alpha"), 0.1), r"joint\[2\]\.alpha"),
    ("shoulder-offset-a1", _set(("joint", 1, "a"), 0.05), r"joint\[1\]\.a"),
    ("elbow-offset-d3", _set(("joint", 2, "d"), 0.02), r"joint\[2\]\.d"),
    ("negative-gear-ratio", _set(("joint", 0, "gear_ratio"), -72.0), r"joint\[0\]\.gear_ratio"),
    (
        "fractional-encoder",
        _set(("joint", 0, "encoder_counts"), 1000.5),
        r"joint\[0\]\.encoder_counts",
    ),
    ("four-joints", _drop_last_joint, r"joint"),
    # The IK divides by a2·a3: a zero-length upper arm or forearm is not a CRS arm.
    ("zero-a2", _set(("joint", 2, "a"), 0.0), r"joint\[2\]\.a"),
    ("zero-a3", _set(("joint", 3, "a"), 0.0), r"joint\[3\]\.a"),
    # A misspelt key would fall back on a default (metres) or leave a value unread.
    ("misspelt-length-unit", _prepend("length_units", "mm"), r"length_units.*length_unit'"),
    (
        "misspelt-joint-key",
        _set(("joint", 1, "max_velocty"), 3.67),
        r"joint\[1\]\.max_velocty.*max_velocity'",
    ),
    ("unknown-link-key", _set(("joint", 0, "link", "colour"), "red"), r"joint\[0\]\.link\.colour"),
    ("unknown-column-key", _set(("base_column", "radious"), 0.1), r"base_column\.radious"),
    ("unknown-top-key", _prepend("colour", "red"), r"'colour': unknown key"),
    # Friction and inertia were checked only when a plant was built (a demo), not on reading.
    (
        "misspelt-friction-kind",
        _set(("joint", 0, "friction"), [{"kind": "viscuos", "b": 0.4}]),
        r"joint\[0\]\.friction\[0\]",
    ),
    (
        "negative-viscous",
        _set(("joint", 1, "friction"), [{"kind": "viscous", "b": -0.4}]),
        r"joint\[1\]\.friction\[0\]",
    ),
    (
        "not-a-joint-friction",
        _set(("joint", 2, "friction"), [{"kind": "gravity", "mgl": 1.0}]),
        r"joint\[2\]\.friction\[0\]: 'gravity' is no joint friction",
    ),
    (
        "inertia-breaks-triangle-inequality",
        _set(("joint", 0, "link", "inertia"), [0.020, 0.001, 100.0, 0.0, 0.0, 0.0]),
        r"joint\[0\]\.link\.inertia.*triangle inequality",
    ),
    (
        "inertia-not-semidefinite",
        _set(("joint", 3, "link", "inertia"), [0.01, 0.01, 0.01, 0.05, 0.0, 0.0]),
        r"joint\[3\]\.link\.inertia.*positive semidefinite",
    ),
    # Two joints of one name would make a URDF with two joints of that name.
    ("duplicate-joint-name", _set(("joint", 1, "name"), "waist"), r"joint\[1\]\.name.*joint\[0\]"),
]


@pytest.mark.parametrize(
    ("edit", "field"), [m[1:] for m in MALFORMED], ids=[m[0] for m in MALFORMED]
)
def test_malformed_copy_names_file_and_field(seed_data, tmp_path, edit, field):
    data = copy.deepcopy(seed_data)
    edit(data)
    path = tmp_path / "bad-robot.toml"
    path.write_text(dump_robot(data), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_arm(path)
    message = str(info.value)
    assert str(path) in message, f"the message does not name the file: {message}"
    assert re.search(field, message), f"the message does not name the field {field!r}: {message}"


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text(SEED_FILE.read_text(encoding="utf-8") + "\n[[joint]\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=re.escape(str(path))):
        load_arm(path)
