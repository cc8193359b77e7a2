"""The DC-motor bench as a device process: a 20° step sent over the bus sticks short under PD
alone and reaches the target with the tuner's dither — as the friction study finds in-process."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

from tests.ports import free_port_block

from cellctl.bus import Bus, BusConfig, JointState
from cellctl.bus.keys import key

STEP = math.radians(20.0)


def step_error(dither: tuple[float, float]) -> float:
    """The relative steady-state error [-] of a 20° step sent to a device process."""
    port = free_port_block(2)
    received: list[JointState] = []
    with Bus(BusConfig.listener(port)) as bus:
        bus.subscribe("cellctl/bench/dc-motor/joints", JointState, received.append)
        setpoint = bus.publisher(key("bench", "test", "setpoint"), JointState)
        device = subprocess.Popen(
            [
                *(sys.executable, "-m", "cellctl.devices", "dc-motor", "--cell", "bench"),
                *("--config", json.dumps({"dither": list(dither)})),
                *("--connect", f"tcp/127.0.0.1:{port}"),
            ],
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            deadline = time.monotonic() + 20.0
            while not received and time.monotonic() < deadline:
                time.sleep(0.05)
            assert received, "the device never published"
            setpoint.put(JointState(stamp=1.0, q=(STEP,)))
            time.sleep(1.5)  # the step settles (the study measures 0.8-1.0 s after the step)
        finally:
            device.send_signal(signal.SIGINT)
            _, log = device.communicate(timeout=10)
    assert device.returncode == 0, log
    assert received[-1].q_ref == (STEP,)
    return abs(STEP - received[-1].q[0]) / STEP


def test_dither_breaks_the_stiction_that_stops_pd_short() -> None:
    pd_alone = step_error((0.0, 0.0))
    dithered = step_error((1.59, 46.4))  # the tuner's choice for this bench
    assert pd_alone > 0.2  # friction/kp short of the target (the study: 38 %)
    assert dithered < 0.02  # the study: 0.03 %, median over phases
    assert dithered < 0.1 * pd_alone
