"""The pendulum device as a real process on Zenoh: a short campaign at time_scale 0 reports one
event per trial and then the summary, and exits 0 by itself; a stop command ends it early; with
the Arduino driver, the same campaign runs over a pseudo-terminal on the rig's emulator."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest
from tests.ports import listening_bus

from cellctl.bus import Command
from cellctl.bus.keys import key
from cellctl.bus.messages import RigEvent, RigState
from cellctl.devices.pendulum import NAMES, PendulumDeviceConfig
from cellctl.errors import ConfigError
from drivers.pendulum_arduino import PendulumArduinoEmulator

CELL = "lab"
EMULATOR_SPEED = 10.0  # the emulated rig's loop this much faster than the wall clock


def run_device(
    config: dict[str, object], stop_after: float | None = None
) -> tuple[list[RigEvent], list[RigState], int, str]:
    events: list[RigEvent] = []
    states: list[RigState] = []
    with listening_bus() as (bus, port):
        bus.subscribe(key(CELL, "pendulum", "outcome"), RigEvent, events.append)
        bus.subscribe(key(CELL, "pendulum", "rig_state"), RigState, states.append)
        command = bus.publisher(key(CELL, "test", "command"), Command)
        device = subprocess.Popen(
            [
                *(sys.executable, "-m", "cellctl.devices", "pendulum", "--cell", CELL),
                *("--config", json.dumps(config)),
                *("--connect", f"tcp/127.0.0.1:{port}"),
            ],
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            deadline = time.monotonic() + 25.0
            while device.poll() is None and time.monotonic() < deadline:
                if stop_after is not None and states and states[-1].values[0] > stop_after:
                    command.put(Command(stamp=time.monotonic(), action="stop", source="test"))
                    stop_after = None
                time.sleep(0.05)
            time.sleep(0.2)  # the last messages arrive
        finally:
            if device.poll() is None:
                device.kill()
            _, log = device.communicate(timeout=10)
    return events, states, device.returncode, log


def test_a_short_campaign_reports_every_trial_then_the_summary_and_exits() -> None:
    config = {
        "time_scale": 0,
        "swing_ups": ["sign_based"],
        "stabilisers": ["lqg"],
        "hold_s": 12.0,
        "tip_mass_changes": [0.0],
    }
    events, states, code, log = run_device(config)
    assert code == 0, log
    assert [e.event for e in events] == ["swing_up", "stabilise", "summary"], log
    summary = json.loads(events[-1].detail)
    nominal = summary["cases"]["nominal"]
    assert nominal["swung_up"]["sign_based"] is True
    assert nominal["time_to_catch_s"]["sign_based"] < 10.0
    assert nominal["held"]["lqg"] is True
    assert nominal["mse_angle_rad"]["lqg"] is not None
    assert states and states[-1].names == NAMES
    t = [s.values[0] for s in states]
    assert t == sorted(t) and t[-1] > 15.0  # sim time ran ahead of the wall clock
    stamps = [s.stamp for s in states]
    assert stamps == sorted(stamps)


def test_a_stop_command_turns_the_control_off_and_finishes() -> None:
    events, _states, code, log = run_device({"time_scale": 0, "hold_s": 60.0}, stop_after=2.0)
    assert code == 0, log
    assert events and events[-1].event == "summary", log
    assert "stop command" in json.loads(events[-1].detail)["stopped"]


def test_config_refuses_unknown_keys_and_bad_values() -> None:
    with pytest.raises(ConfigError, match=r"pendulum: unknown key.*speed"):
        PendulumDeviceConfig.from_mapping({"speed": 2}, "pendulum")
    with pytest.raises(ConfigError, match="choose from pid, lqg, smc"):
        PendulumDeviceConfig.from_mapping({"stabilisers": ["mpc"]}, "pendulum")
    with pytest.raises(ConfigError, match="port"):
        PendulumDeviceConfig.from_mapping({"driver": "pendulum_arduino"}, "pendulum")
    with pytest.raises(ConfigError, match="time_scale"):
        PendulumDeviceConfig.from_mapping({"time_scale": -1}, "pendulum")


def test_config_takes_a_disturbance_table_for_the_simulated_rig_only() -> None:
    table = {"cart_force_rms": 1.0, "pendulum_torque_rms": 0.001, "seed": 4}
    config = PendulumDeviceConfig.from_mapping({"disturbance": table}, "pendulum")
    assert config.disturbance.active and config.disturbance.seed == 4
    assert not PendulumDeviceConfig.from_mapping({}, "pendulum").disturbance.active
    with pytest.raises(ConfigError, match=r"pendulum\.disturbance: unknown key\(s\) rms"):
        PendulumDeviceConfig.from_mapping({"disturbance": {"rms": 1.0}}, "pendulum")
    with pytest.raises(ConfigError, match=r"pendulum\.disturbance: .*simulated rig's only"):
        PendulumDeviceConfig.from_mapping(
            {"driver": "pendulum_arduino", "port": "/dev/null", "disturbance": table}, "pendulum"
        )


def test_the_device_runs_its_campaign_through_the_serial_driver_and_exits() -> None:
    with PendulumArduinoEmulator(speed=EMULATOR_SPEED) as emulator:
        config = {
            "driver": "pendulum_arduino",
            "port": emulator.port,
            "swing_ups": ["pendulum_energy"],
            "stabilisers": ["lqg"],
            "hold_s": 11.0,
            "tip_mass_changes": [0.0],
        }
        events, states, code, log = run_device(config)
        commands = list(emulator.commands)
    assert code == 0, log
    assert [e.event for e in events] == ["swing_up", "stabilise", "summary"], log
    summary = json.loads(events[-1].detail)
    assert summary["driver"] == "pendulum_arduino"
    nominal = summary["cases"]["nominal"]
    assert nominal["swung_up"]["pendulum_energy"] is True
    assert nominal["time_to_catch_s"]["pendulum_energy"] < 10.0
    assert nominal["held"]["lqg"] is True and nominal["mse_angle_rad"]["lqg"] is not None
    assert not nominal["rail_contact"]["stabilise:lqg"]
    # what crossed the serial line: each trial's set-up, and control off at the end
    assert commands.count("r") == 2 and commands.count("swup=2") == 2 and "stab=2" in commands
    assert commands[-1] == "0"
    assert states and states[-1].names == NAMES
    assert max(s.values[6] for s in states) == 2.0  # rig_state saw the stabiliser active
