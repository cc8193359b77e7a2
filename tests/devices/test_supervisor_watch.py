"""A device process whose supervisor is killed stops by itself, as on SIGINT.

Before, after `kill -9` of the cell daemon, the robot, plotter and tracker kept their 1 kHz loops
running for as long as anyone cared to wait, with nobody supervising or recording them. Here a
stand-in supervisor starts a real device process and is killed; the device must notice, reach
its safe state and exit well inside its own `--duration`.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.ports import free_port_block

SUPERVISOR = """
import subprocess, sys, time
log = open(sys.argv[1], "wb")
device = subprocess.Popen(
    [sys.executable, "-m", "cellctl.devices", "dc-motor", "--cell", "watch",
     "--listen", f"tcp/127.0.0.1:{sys.argv[2]}", "--duration", "60"],
    stdout=log, stderr=subprocess.STDOUT,
)
print(device.pid, flush=True)
time.sleep(120)
"""


def _running(pid: int) -> bool:
    """Whether `pid` still runs (a zombie nobody reaps has stopped running)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


def _wait_for(predicate: object, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if callable(predicate) and predicate():
            return True
        time.sleep(0.05)
    return False


def test_a_device_whose_supervisor_is_killed_stops_by_itself(tmp_path: Path) -> None:
    log = tmp_path / "device.log"
    supervisor = subprocess.Popen(
        [sys.executable, "-c", SUPERVISOR, str(log), str(free_port_block(1))],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert supervisor.stdout is not None
    device = int(supervisor.stdout.readline())
    try:
        assert _wait_for(lambda: "up (period" in log.read_text(errors="replace"), 30.0)
        time.sleep(0.3)
        assert _running(device)  # a live supervisor: the device runs on
        supervisor.send_signal(signal.SIGKILL)
        supervisor.wait()
        assert _wait_for(lambda: not _running(device), 10.0), log.read_text()
    finally:
        supervisor.kill()
        if _running(device):
            os.kill(device, signal.SIGKILL)
    text = log.read_text()
    assert f"its supervisor (pid {supervisor.pid}) is gone; stopping" in text
    assert "down after" in text  # the runner's clean exit, the safe state reached


def test_the_daemon_names_itself_the_supervisor_of_its_devices(tmp_path: Path) -> None:
    """Named, not read by the device as its parent when it gets round to it: a daemon killed
    while the device still imports would otherwise leave it one that never stops."""
    from cellctl.cell.daemon import DeviceProcess

    listen = ["--cell", "watch", "--listen", f"tcp/127.0.0.1:{free_port_block(1)}"]
    device = DeviceProcess("dc-motor", [*listen, "--duration", "30"], tmp_path / "d.log")
    try:
        cmdline = Path(f"/proc/{device.process.pid}/cmdline")
        assert _wait_for(lambda: cmdline.read_bytes() != b"", 5.0)  # empty just after exec
        argv = cmdline.read_bytes().split(b"\0")
        assert argv[argv.index(b"--supervisor") + 1] == str(os.getpid()).encode()
    finally:
        device.stop()
