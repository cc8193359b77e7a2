"""The plotter device on the real HP-GL driver: a device process opens the emulator's
pseudo-terminal as it would the serial port, and the emulated carriage follows the program."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
from tests.ports import free_port_block

from cellctl.bus import Bus, BusConfig
from cellctl.devices.plotter import motion_from_mapping
from drivers.roland_hpgl import HpglEmulator

MOTION = {"kind": "line", "speed": 0.03, "extent": 0.02, "heading_deg": 30.0}


def test_the_device_drives_the_plotter_along_its_program() -> None:
    port = free_port_block(2)
    with HpglEmulator() as emulator, Bus(BusConfig.listener(port)):
        config = {"driver": "roland_hpgl", "port": emulator.port, "motion": MOTION}
        device = subprocess.Popen(
            [
                *(sys.executable, "-m", "cellctl.devices", "plotter", "--cell", "bench"),
                *("--config", json.dumps(config), "--connect", f"tcp/127.0.0.1:{port}"),
            ],
            stderr=subprocess.PIPE,
            text=True,
        )
        track = []
        try:
            deadline = time.monotonic() + 6.0
            while time.monotonic() < deadline and device.poll() is None:
                snap = emulator.snapshot()
                track.append((snap.x, snap.y))
                time.sleep(0.02)
        finally:
            device.send_signal(signal.SIGINT)
            _, log = device.communicate(timeout=10)
        final = emulator.snapshot()
    assert device.returncode == 0, log
    assert not final.moving and not final.pen_down  # stopped, pen up
    xy = np.array(track) - np.array([0.140, 0.100])  # W's origin on the bed
    motion = motion_from_mapping(MOTION, "motion")
    heading = np.array([math.cos(motion.heading), math.sin(motion.heading)])
    along = xy @ heading
    across = xy @ np.array([-heading[1], heading[0]])
    moved = along[len(along) // 3 :]  # after the first move out to the program
    assert moved.max() - moved.min() > 1.5 * motion.extent  # swept the line back and forth
    assert np.abs(across[len(across) // 3 :]).max() < 1e-3  # along the programmed heading
