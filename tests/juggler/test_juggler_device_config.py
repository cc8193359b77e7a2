"""The juggler device's settings: defaults, unknown keys and bad values refused by name."""

from __future__ import annotations

import pytest

from cellctl.devices.juggler import JugglerDeviceConfig
from cellctl.errors import ConfigError


def test_defaults_and_values() -> None:
    c = JugglerDeviceConfig.from_mapping({"throws": 4, "throw": "forward", "time_scale": 0}, "j")
    assert (c.name, c.throws, c.throw, c.perturbations, c.time_scale) == (
        "juggler",
        4,
        "forward",
        True,
        0.0,
    )
    assert c.campaign().throw == "forward"
    assert c.ball_sensor and c.campaign().ball_sensor  # the tracker on by default
    off = JugglerDeviceConfig.from_mapping({"ball_sensor": False}, "j")
    assert not off.campaign().ball_sensor


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"throws": 2, "speed": 1}, "juggler: unknown key"),
        ({"throws": 2, "throw": "sideways"}, "juggler.throw"),
        ({"throws": 0}, "juggler.throws"),
        ({"throws": 2, "time_scale": -1.0}, "juggler.time_scale"),
        ({"throws": "3"}, "juggler.throws"),
        ({"throws": 2, "perturbations": "yes"}, "juggler.perturbations"),
        ({"throws": 2, "ball_sensor": 1}, "juggler.ball_sensor"),
    ],
)
def test_bad_settings_are_refused_naming_where_and_what(
    data: dict[str, object], message: str
) -> None:
    with pytest.raises(ConfigError, match=message):
        JugglerDeviceConfig.from_mapping(data, "juggler")
