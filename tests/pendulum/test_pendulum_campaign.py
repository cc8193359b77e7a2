"""Issue 8's targets, measured on the simulated rig with every friction and the quantization."""

from __future__ import annotations

from typing import Any

import pytest

from cellctl.control.pendulum_campaign import (
    THESIS_MSE,
    Campaign,
    CampaignSpec,
    case_name,
    run_campaign,
    summarize,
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


def test_the_complete_campaign_says_every_planned_trial_ran(report: dict) -> None:  # type: ignore[type-arg]
    assert (report["trials_run"], report["trials_planned"]) == (12, 12)
    assert not report["stopped_early"] and report["targets_met"] and report["swung_up"]


ONE_OF_EACH = CampaignSpec(
    swing_ups=("pendulum_energy",), stabilisers=("lqg",), tip_mass_changes=(0.0,)
)


def test_a_campaign_halted_before_any_trial_ended_meets_no_target() -> None:
    """all() over no trials is True: the summary said swung_up and targets_met after a Ctrl-C
    that came before the first trial ended."""
    campaign = Campaign(ONE_OF_EACH)
    for _ in range(10):
        campaign.step()
    campaign.halt()
    summary = campaign.summary()
    assert summary["stopped_early"] and (summary["trials_run"], summary["trials_planned"]) == (0, 2)
    assert summary["swung_up"] is False and summary["targets_met"] is False


def test_a_campaign_halted_during_the_hold_does_not_pass_the_hold_target() -> None:
    """An e-stop during the LQG hold: the swing-up trial had ended and passed; the hold was
    never measured, yet its target read true."""
    campaign = Campaign(ONE_OF_EACH)
    while not campaign.results:
        campaign.step()
    campaign.halt()
    summary = campaign.summary()
    nominal = summary["cases"]["nominal"]
    assert nominal["swung_up"] == {"pendulum_energy": True} and nominal["held"] == {}
    assert nominal["targets"] == {
        "catch_within_10s": True,
        "hold_30s_mse_no_rail": False,
        "all": False,
    }
    assert summary["stopped_early"] and summary["trials_run"] == 1
    assert summary["swung_up"] is True and summary["targets_met"] is False


def test_a_target_no_trial_tests_is_none_and_not_met() -> None:
    """A spec of swing-ups only (a cell file may give one, as code may) tests no hold."""
    spec = CampaignSpec(swing_ups=("pendulum_energy",), stabilisers=(), tip_mass_changes=(0.0,))
    summary = run_campaign(spec)
    targets = summary["cases"]["nominal"]["targets"]
    assert targets["catch_within_10s"] is True and targets["hold_30s_mse_no_rail"] is None
    assert not summary["stopped_early"] and summary["targets_met"] is False


def test_the_report_gives_the_mse_window_used() -> None:
    """A 3 s hold takes its MSE over the whole hold, catch transient included: the report said
    mse_window_s 10."""
    assert summarize([], CampaignSpec(hold_s=3.0))["mse_window_s"] == 3.0
    assert summarize([], CampaignSpec(hold_s=30.0))["mse_window_s"] == 10.0


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"tip_mass_changes": (0.0, 0.0004)}, r"0 and 0\.0004 kg are the same case 'nominal'"),
        ({"tip_mass_changes": (-0.026, -0.0261)}, "same case 'minus_26g'"),
        ({"stabilisers": ("lqg", "pid", "lqg")}, "stabilisers names lqg more than once"),
        ({"swing_ups": ("sign_based", "sign_based")}, "swing_ups names sign_based more than"),
        ({"tip_mass_changes": ()}, "tip_mass_changes is empty"),
        ({"swing_ups": (), "stabilisers": ()}, "nothing to run"),
    ],
)
def test_a_repeated_method_or_case_or_an_empty_plan_is_refused(
    spec: dict[str, Any], message: str
) -> None:
    """Results are keyed by name: a repeat overwrote the first (a case kept its first trial's
    tip mass and its last trial's figures)."""
    with pytest.raises(ConfigError, match=message):
        CampaignSpec(**spec)
