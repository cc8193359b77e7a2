"""The model file form: the real EMPS files, exact round trips, and malformed files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cellctl.effects import (
    AxisModel,
    Coulomb,
    CoulombAsymmetric,
    CoulombPosition,
    Deadzone,
    Delay,
    DragQuadratic,
    Effect,
    Gravity,
    Stribeck,
    TorqueSaturation,
    Viscous,
    ViscousPower,
    load_axis_model,
    loads_axis_model,
)
from cellctl.errors import ConfigError

EMPS = Path("/work/shared/data/emps")

VALID = """\
name = "tilt"
input = "u"
coordinate = "q"
inertia = 0.0131
gain = 0.12753

[[effect]]
kind = "coulomb"
fc = 0.0225

[[effect]]
kind = "viscous"
b = 0.0436
"""

ONE_OF_EVERYTHING = AxisModel(
    name='every "kind"\\ \t\x7f ü',
    input="u",
    coordinate="q",
    inertia=0.0131,
    gain=-0.12753,
    effects=(
        Viscous(0.0436),
        ViscousPower(0.021, 1.71),
        DragQuadratic(1e-5),
        Coulomb(0.0225),
        CoulombAsymmetric(0.02, 0.03),
        CoulombPosition(0.02, 0.001, 0.03, -0.002),
        Stribeck(0.02, 0.04, 0.01),
        Gravity(0.3, 0.1),
        TorqueSaturation(2.0, 30.0),
        Deadzone(0.05),
        Delay(0.004),
    ),
)


def test_loads_the_emps_full_model() -> None:
    m = load_axis_model(EMPS / "model-full.toml")
    assert (m.name, m.input, m.coordinate) == ("emps-full", "force", "q")
    assert (m.inertia, m.gain) == (95.1089, 1.0)
    assert m.effects == (Viscous(203.5034), CoulombAsymmetric(17.2287, 23.5583))
    assert m.friction_effects == m.effects and m.delay_seconds == 0.0
    assert float(m.friction_torque(0.0, 0.1)) == pytest.approx(203.5034 * 0.1 + 17.2287)
    assert float(m.breakaway(0.0, -1.0)) == 23.5583


def test_loads_the_emps_model_without_coulomb() -> None:
    m = load_axis_model(EMPS / "model-no-coulomb.toml")
    assert m.kinds == ("viscous",)
    assert float(m.breakaway(0.0, 1.0)) == 0.0


@pytest.mark.parametrize("name", ["model-full.toml", "model-no-coulomb.toml"])
def test_real_files_round_trip(name: str, tmp_path: Path) -> None:
    m = load_axis_model(EMPS / name)
    assert loads_axis_model(m.dumps()) == m
    m.save(tmp_path / name)
    assert load_axis_model(tmp_path / name) == m


def test_one_of_everything_round_trips(tmp_path: Path) -> None:
    m = ONE_OF_EVERYTHING
    m.save(tmp_path / "m.toml")
    back = load_axis_model(tmp_path / "m.toml")
    assert back == m
    assert back.dumps() == m.dumps()
    assert back.delay_seconds == 0.004


floats = st.floats(allow_nan=False, allow_infinity=False)
nonneg = st.floats(0.0, 1e300)
pos = st.floats(1e-300, 1e300)
effects = st.one_of(
    st.builds(Viscous, nonneg),
    st.builds(ViscousPower, nonneg, pos),
    st.builds(Coulomb, nonneg, nonneg),
    st.builds(CoulombPosition, floats, floats, floats, floats),
    st.builds(Stribeck, nonneg, nonneg, pos, pos),
    st.builds(Gravity, floats, floats),
    st.builds(TorqueSaturation, nonneg, pos),
)


@given(
    st.text(),
    st.text(min_size=1).filter(lambda c: c != "t"),  # "t" is the time column
    pos,
    floats,
    st.lists(effects, max_size=4),
)
def test_any_model_round_trips_exactly(
    name: str, column: str, inertia: float, gain: float, fx: list[Effect]
) -> None:
    m = AxisModel(name, column, f"{column} q", inertia, gain, tuple(fx))
    assert loads_axis_model(m.dumps()) == m


def test_helpers_build_corrected_models() -> None:
    m = loads_axis_model(VALID)
    fixed = m.without("viscous").with_effects((*m.without("viscous").effects, ViscousPower(1, 2)))
    assert fixed.kinds == ("coulomb", "viscous_power")
    assert m.replace(inertia=2.0).inertia == 2.0 and m.inertia == 0.0131
    with pytest.raises(ConfigError, match="inertia"):
        m.replace(inertia=-1.0)


def test_actuator_chain() -> None:
    m = AxisModel("a", "u", "q", 1.0, 2.0, (Deadzone(0.5), TorqueSaturation(3.0, 10.0)))
    np.testing.assert_allclose(m.actuator_torque([0.4, 1.0, 5.0, -5.0], 0.0), [0, 1, 3, -3])
    assert float(m.actuator_torque(5.0, 5.0)) == 1.5  # 3·(1 − 5/10)


# ---- malformed files ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ('kind = "coulomb"', 'kind = "friction"', "kind"),
        ("inertia = 0.0131\n", "", "inertia"),
        ('name = "tilt"\n', "", "name"),
        ("fc = 0.0225\n", "", "fc"),
        ("inertia = 0.0131", 'inertia = "heavy"', "inertia"),
        ("b = 0.0436", 'b = "0.0436"', "b"),
        ("gain = 0.12753", "gain = true", "gain"),
        ("inertia = 0.0131", "inertia = -0.0131", "inertia"),
        ("inertia = 0.0131", "inertia = 0", "inertia"),
        ("inertia = 0.0131", "inertia = nan", "inertia"),
        ("b = 0.0436", "b = -0.0436", "b"),
        ("b = 0.0436", "b = 0.0436\nc = 1.0", "c"),
        ('input = "u"', "input = 3", "input"),
        ('input = "u"', 'input = "u"\ninputs = "v"', "inputs"),
    ],
)
def test_malformed_files_name_the_file_and_the_field(
    tmp_path: Path, old: str, new: str, field: str
) -> None:
    assert old in VALID
    path = tmp_path / "broken.toml"
    path.write_text(VALID.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_axis_model(path)
    message = str(info.value)
    assert str(path) in message
    assert f"'{field}'" in message


def test_unknown_kind_lists_the_valid_kinds(tmp_path: Path) -> None:
    path = tmp_path / "m.toml"
    path.write_text(VALID.replace('"coulomb"', '"columb"'), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_axis_model(path)
    for kind in ("viscous", "coulomb", "stribeck", "delay", "effect[0]"):
        assert kind in str(info.value)


@pytest.mark.parametrize(
    "text",
    ["name = [", VALID.replace("[[effect]]", "[effect]", 1).split("[[effect]]")[0]],
)
def test_invalid_toml_or_shape(tmp_path: Path, text: str) -> None:
    path = tmp_path / "m.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=str(path).replace("\\", "\\\\")):
        load_axis_model(path)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nowhere\.toml"):
        load_axis_model(tmp_path / "nowhere.toml")


def test_no_effects_is_a_valid_model() -> None:
    m = loads_axis_model(VALID.split("[[effect]]", maxsplit=1)[0])
    assert m.effects == ()
    assert float(m.friction_torque(0.0, 1.0)) == 0.0
    assert math.isclose(float(m.actuator_torque(2.0, 0.0)), 2 * 0.12753)
