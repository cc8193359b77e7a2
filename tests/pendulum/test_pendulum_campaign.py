"""Issue 8's targets, measured on the simulated rig with every friction and the quantization."""

from __future__ import annotations

import pytest

from cellctl.control.pendulum_campaign import (
    THESIS_MSE,
    CampaignSpec,
    case_name,
    run_campaign,
)
from cellctl.errors import ConfigError


@pytest.fixture(scope="module")
def report() -> dict:  # type: ignore[type-arg]
    return run_campaign(CampaignSpec(tip_mass_changes=(0.0, -0.050)))


@pytest.mark.parametrize("case", ["nominal", "minus_50g"])
def test_every_swing_up_catches_within_10_s_without_touching_a_stop(
    report: dict, case: str
) -> None:  # type: ignore[type-arg]
    c = report["cases"][case]
    for method in ("full_energy", "pendulum_energy", "sign_based"):
        assert c["swung_up"][method], method
        assert c["time_to_catch_s"][method] <= 10.0, method
        assert not c["rail_contact"][f"swing_up:{method}"], method


@pytest.mark.parametrize("case", ["nominal", "minus_50g"])
def test_every_stabiliser_holds_30_s_within_the_thesis_mse(report: dict, case: str) -> None:  # type: ignore[type-arg]
    c = report["cases"][case]
    for name, (_, mse_angle) in THESIS_MSE.items():
        assert c["held"][name] and c["held_s"][name] >= 30.0, name
        assert c["mse_angle_rad"][name] <= mse_angle, name
        assert not c["rail_contact"][f"stabilise:{name}"], name
    assert c["targets"]["all"]


def test_case_names_and_bad_specs() -> None:
    assert case_name(0.0) == "nominal"
    assert case_name(-0.026) == "minus_26g"
    with pytest.raises(ConfigError, match="choose from pid, lqg, smc"):
        CampaignSpec(stabilisers=("mpc",))
