"""The tracker device on the real Fastrak driver: a device process opens the emulator's
pseudo-terminal as it would the serial port, and publishes the same `pose` messages the
simulated tracker does, matching the poses the emulator sent."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
from tests.ports import free_port_block

from cellctl.bus import Bus, BusConfig, PoseSample
from cellctl.devices.streams import pose_matrix
from cellctl.geometry import Array, rot_z, transform
from drivers.fastrak import FastrakEmulator


def X_SR_true(t: float) -> Array:
    a = 0.6 * t
    return transform(rot_z(0.3 * math.sin(a)), [0.4 + 0.05 * math.cos(a), 0.05 * math.sin(a), 0.1])


def test_the_device_publishes_what_the_fastrak_measured() -> None:
    port = free_port_block(2)
    received: list[PoseSample] = []
    with FastrakEmulator(X_SR_true) as emulator, Bus(BusConfig.listener(port)) as bus:
        bus.subscribe("cellctl/bench/tracker/pose", PoseSample, received.append)
        config = {"sensor": "fastrak", "spec": {"port": emulator.port, "units": "cm"}}
        device = subprocess.Popen(
            [
                *(sys.executable, "-m", "cellctl.devices", "tracker", "--cell", "bench"),
                *("--config", json.dumps(config), "--connect", f"tcp/127.0.0.1:{port}"),
            ],
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            deadline = time.monotonic() + 20.0
            while len(received) < 120 and time.monotonic() < deadline:
                time.sleep(0.05)
        finally:
            device.send_signal(signal.SIGINT)
            _, log = device.communicate(timeout=10)
        history = emulator.history
    assert device.returncode == 0, log
    assert len(received) >= 120, log  # a second of the 120 Hz stream
    stamps = np.array([m.stamp for m in received])
    assert np.all(np.diff(stamps) > 0)
    assert 0.9 / 120 < np.median(np.diff(stamps)) < 1.1 / 120
    sent_t = np.array([h.t_sample for h in history])
    offsets = []
    for message in received[10:]:
        i = int(np.argmin(np.abs(sent_t - message.stamp)))
        offsets.append(message.stamp - sent_t[i])
        X = pose_matrix(message)
        np.testing.assert_allclose(X[:3, 3], history[i].X_SR[:3, 3], atol=2e-4)  # 0.01 cm steps
        np.testing.assert_allclose(X[:3, :3], history[i].X_SR[:3, :3], atol=5e-3)
    # The stamp is the sampling time, not the arrival (4 ms of device latency and the wire
    # later): the driver's grid puts it within a fraction of a period of the emulator's.
    assert abs(float(np.median(offsets))) < 1e-3
    assert float(np.max(np.abs(offsets))) < 3.5e-3
