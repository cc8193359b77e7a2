"""Rig values that the devices cannot run are refused when the cell file is loaded, naming the
file and the key: before, some passed the load and crashed the device process with a traceback
that named neither (a negative tip mass in the middle of the campaign, a negative juggler
seed in numpy's SeedSequence), and some tested nothing and passed every target."""

from __future__ import annotations

from pathlib import Path

import pytest

from cellctl.cell.config import load_cell
from cellctl.devices.pendulum import PendulumDeviceConfig
from cellctl.errors import ConfigError


@pytest.mark.parametrize(
    ("table", "message"),
    [
        (
            "[pendulum]\ntip_mass_changes = [0.0, -0.3]\n",
            r"\[pendulum\]\.tip_mass_changes: -0\.3 kg leaves a tip mass of -0\.049 kg",
        ),
        (
            "[pendulum]\nswing_ups = []\nstabilisers = []\n",
            r"\[pendulum\]: campaign: swing_ups and stabilisers are both empty: nothing to run",
        ),
        ("[pendulum]\ntip_mass_changes = []\n", r"\[pendulum\]\.tip_mass_changes: is empty"),
        (
            "[pendulum]\ntip_mass_changes = [0.0, 0.0004]\n",
            r"\[pendulum\]: .*tip_mass_changes 0 and 0\.0004 kg are the same case 'nominal'",
        ),
        (
            "[pendulum]\nstabilisers = ['lqg', 'pid', 'lqg']\n",
            r"\[pendulum\]: .*stabilisers names lqg more than once",
        ),
        ("[juggler]\nseed = -1\n", r"\[juggler\]\.seed: must be a whole number ≥ 0, got -1"),
        # Infeasible throws: before, refused only by the device, after the cell had started,
        # with the planner's message alone and no key.
        (
            "[juggler]\nthrow = 'forward'\nflight_time = 100.0\n",
            r"\[juggler\]\.flight_time = 100 s \(planner = 'ruckig'\): forward throw: the ball "
            r"never comes back down to the cradle$",
        ),
        (
            "[juggler]\nthrow = 'forward'\nflight_time = 0.01\n",
            r"\[juggler\]\.flight_time = 0\.01 s \(planner = 'ruckig'\): .*flight is too short",
        ),
        (
            "[juggler]\nheight = 0.001\n",
            r"\[juggler\]\.height = 0\.001 m \(planner = 'ruckig'\): throw refused before "
            r"motion: tilt reaches",
        ),
        # The planner's limits decide too: each of these the other planner throws.
        (
            "[juggler]\nthrow = 'forward'\nflight_time = 0.95\n",
            r"\[juggler\]\.flight_time = 0\.95 s \(planner = 'ruckig'\): .*; "
            r"planner = 'piecewise' would throw it$",
        ),
        (
            "[juggler]\nheight = 0.04\nplanner = 'piecewise'\n",
            r"\[juggler\]\.height = 0\.04 m \(planner = 'piecewise'\): .*; "
            r"planner = 'ruckig' would throw it$",
        ),
    ],
)
def test_a_rig_value_the_device_cannot_run_is_refused_at_load(
    tmp_path: Path, table: str, message: str
) -> None:
    path = tmp_path / "rig.toml"
    path.write_text(table)
    with pytest.raises(ConfigError, match=message) as refused:
        load_cell(path)
    assert str(path) in str(refused.value)


@pytest.mark.parametrize("empty", ["swing_ups", "stabilisers"])
def test_one_empty_pendulum_method_list_loads_as_the_campaign_allows(
    tmp_path: Path, empty: str
) -> None:
    """The cell file is held to CampaignSpec's rule (one list may be empty, not both); it had
    refused either alone, so the summary's None for an untested target was unreachable."""
    path = tmp_path / "rig.toml"
    path.write_text(f"[pendulum]\n{empty} = []\n")
    table = load_cell(path).rigs["pendulum"]
    spec = PendulumDeviceConfig.from_mapping(table, "[pendulum]").campaign_spec()
    assert getattr(spec, empty) == ()
