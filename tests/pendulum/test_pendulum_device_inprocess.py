"""The pendulum device stepped in-process on a fake wall clock, its publishers replaced by
lists: how much one update may simulate, and what a stop leaves on the bus."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import pytest

from cellctl.bus.messages import EStop, RigEvent, RigState
from cellctl.control.pendulum_campaign import RIG_STATE_NAMES
from cellctl.control.pendulum_loop import LOOP_PERIOD
from cellctl.devices import pendulum
from cellctl.devices.pendulum import BUSY_SHARE, PendulumDevice, PendulumDeviceConfig

SHORT = {"swing_ups": ["sign_based"], "stabilisers": ["lqg"], "hold_s": 12.0}
TICK = 0.001  # [s] the fake wall clock moves on by this at every reading
ENGAGE_UPDATES = 200  # each steps the sim for 70 % of a 20 ms period: 2.8 s of wall at most


@dataclass
class Sent:
    """A publisher that keeps what it was given."""

    messages: list[Any] = field(default_factory=list)

    def put(self, message: Any) -> None:
        self.messages.append(message)


class FakeClock:
    """time.monotonic that moves on TICK at every reading: one reading per sim step."""

    def __init__(self) -> None:
        self.t = 0.0

    def monotonic(self) -> float:
        self.t += TICK
        return self.t


def device_on_lists(config: dict[str, Any]) -> tuple[PendulumDevice, Sent, Sent]:
    device = PendulumDevice(PendulumDeviceConfig.from_mapping(config, "pendulum"))
    states, outcomes = Sent(), Sent()
    device._state_pub, device._outcome_pub = states, outcomes  # type: ignore[assignment]
    return device, states, outcomes


def value(state: RigState, name: str) -> float:
    return state.values[RIG_STATE_NAMES.index(name)]


def test_an_update_simulates_for_at_most_its_share_of_a_period_at_any_time_scale(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """At time_scale 1000 the sim wanted by 100 s of wall is far more than the whole campaign;
    one update still steps only for BUSY_SHARE of a period, so the stop that follows is seen
    at the next (before: every trial ran inside the first update)."""
    monkeypatch.setattr(pendulum, "time", FakeClock())
    device, _states, outcomes = device_on_lists({**SHORT, "time_scale": 1000.0})
    device.update(100.0)
    steps = round(device.campaign.sim_time / LOOP_PERIOD)
    assert 0 < steps <= BUSY_SHARE * device.period / TICK
    assert not device.campaign.done and not outcomes.messages
    device._on_estop(EStop(stamp=100.0, reason="pressed in a test"))
    device.update(100.02)
    summary = json.loads(outcomes.messages[-1].detail)
    assert summary["stopped"] == "estop: pressed in a test"
    assert device.finished()


def test_a_stopped_campaign_leaves_its_last_state_with_the_control_off() -> None:
    """The viewer shows the last rig_state: after a stop it must say the control is off, not
    the stabiliser that was running."""
    device, states, outcomes = device_on_lists({**SHORT, "time_scale": 0.0})

    def engaged() -> bool:
        return bool(states.messages) and value(states.messages[-1], "controller_index") != 0.0

    now = 0.0
    for _ in range(ENGAGE_UPDATES):  # the first update engages it on an idle machine
        if engaged():
            break
        now += device.period
        device.update(now)
    assert engaged(), f"the controller was still off after {ENGAGE_UPDATES} updates"
    device._on_estop(EStop(stamp=now, reason="pressed in a test"))
    device.update(now + device.period)
    last = states.messages[-1]
    assert value(last, "controller_index") == 0.0 and value(last, "current") == 0.0
    assert isinstance(outcomes.messages[-1], RigEvent)
    assert outcomes.messages[-1].event == "summary"
