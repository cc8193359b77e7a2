"""The campaign: deterministic for a seed, perturbations drawn per throw within their stated
ranges, the report section's keys, most throws caught, an infeasible throw refused up front."""

from __future__ import annotations

import pytest

from cellctl.control.juggler.campaign import Campaign, CampaignConfig, run_campaign
from cellctl.errors import ConfigError
from cellctl.planning.juggler import InfeasibleThrowError


def test_the_same_seed_gives_the_same_campaign_and_another_seed_another() -> None:
    a = run_campaign(CampaignConfig(throws=1, seed=5))
    b = run_campaign(CampaignConfig(throws=1, seed=5))
    c = run_campaign(CampaignConfig(throws=1, seed=6))
    assert a["outcomes"] == b["outcomes"]
    assert a["outcomes"] != c["outcomes"]


def test_vertical_throws_with_perturbations_are_caught() -> None:
    campaign = Campaign(CampaignConfig(throws=8, throw="vertical", seed=2))
    report = campaign.run()
    assert report["throws"] == 8
    assert report["catch_rate"] >= 7 / 8
    err = report["landing_error_m"]
    assert 0.0 < err["mean"] <= err["p95"] <= err["max"]
    for pert in campaign.perturbations:  # drawn within the documented ranges, per throw
        assert 0.9 <= pert.friction_tilt <= 1.1 and 0.95 <= pert.inertia_pan <= 1.05
        assert abs(pert.release_delay) <= 1.5e-3
    assert len({p.friction_tilt for p in campaign.perturbations}) == 8
    budget = report["release_error_budget"]
    assert budget["report_script_deg"][0] < -15.0


def test_forward_throws_with_the_pan_catch_are_caught() -> None:
    report = run_campaign(CampaignConfig(throws=6, throw="forward", seed=3))
    assert report["catch_rate"] >= 4 / 6
    caught = [o for o in report["outcomes"] if o["caught"]]
    assert all(o["landing_m"][0] < -0.6 for o in caught)  # behind the pan axis


def test_an_infeasible_throw_is_refused_before_any_motion() -> None:
    with pytest.raises(InfeasibleThrowError, match="throw refused before motion"):
        Campaign(CampaignConfig(throws=3, height=2.5))


def test_bad_settings_name_the_field() -> None:
    with pytest.raises(ConfigError, match="throw 'sideways'"):
        CampaignConfig(throw="sideways")
