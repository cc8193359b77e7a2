"""The juggler as a device process on Zenoh: a few throws at time_scale 0 end in a summary on
`outcome` (one "throw" event per throw before it), `rig_state` carries the documented names, and
the process exits 0 by itself; an e-stop brings a long campaign to rest and to its summary."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from typing import Any

from tests.ports import listening_bus

from cellctl.bus.keys import key
from cellctl.bus.messages import EStop, RigEvent, RigState
from cellctl.devices.juggler import RIG_STATE_NAMES


def _run(
    config: dict[str, Any], *, estop_after: float | None = None
) -> tuple[list[RigEvent], list[RigState], subprocess.CompletedProcess[str]]:
    events: list[RigEvent] = []
    states: list[RigState] = []
    with listening_bus() as (bus, port):
        bus.subscribe("cellctl/lab/juggler/outcome", RigEvent, events.append)
        bus.subscribe("cellctl/lab/juggler/rig_state", RigState, states.append)
        estop = bus.publisher(key("lab", "test", "estop"), EStop)
        device = subprocess.Popen(
            [
                *(sys.executable, "-m", "cellctl.devices", "juggler", "--cell", "lab"),
                *("--config", json.dumps(config)),
                *("--connect", f"tcp/127.0.0.1:{port}"),
            ],
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            if estop_after is not None:
                deadline = time.monotonic() + 10.0
                while not states and time.monotonic() < deadline:
                    time.sleep(0.02)
                time.sleep(estop_after)
                estop.put(EStop(stamp=time.monotonic(), reason="test: stop the juggler"))
            _, log = device.communicate(timeout=20)
        finally:
            if device.poll() is None:
                device.kill()
        time.sleep(0.2)  # the last messages in flight
    return events, states, subprocess.CompletedProcess(device.args, device.returncode, "", log)


def test_a_few_throws_end_in_a_summary_and_the_process_exits_by_itself() -> None:
    events, states, done = _run({"throws": 3, "time_scale": 0.0, "seed": 1})
    assert done.returncode == 0, done.stderr
    kinds = [e.event for e in events]
    assert kinds == ["throw", "throw", "throw", "summary"], kinds
    summary = json.loads(events[-1].detail)
    assert summary["throws"] == 3
    assert 0.0 <= summary["catch_rate"] <= 1.0
    assert summary["caught"] == sum(json.loads(e.detail)["caught"] for e in events[:-1])
    assert set(summary["landing_error_m"]) >= {"mean", "p95", "max"}
    assert states and states[0].names == RIG_STATE_NAMES
    t = [s.values[0] for s in states]
    assert t == sorted(t) and t[-1] > 3 * 2.0  # simulated time ran: three throws of > 2 s


def test_an_estop_brings_the_arm_to_rest_and_finishes_early() -> None:
    events, _states, done = _run({"throws": 50, "time_scale": 1.0}, estop_after=0.5)
    assert done.returncode == 0, done.stderr
    assert events and events[-1].event == "summary"
    summary = json.loads(events[-1].detail)
    assert summary["stopped_early"] and summary["throws"] < 50
