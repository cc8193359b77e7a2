"""`cellctl run CELL --view` end to end: the page it serves shows the arm in a real browser,
the cell starts once that page has connected (the command's log says so), and the run ends
with its report as without the viewer."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.ports import free_port_block
from tests.view import browser

from cellctl.cell.config import load_cell

ROOT = Path(__file__).resolve().parents[2]
CELL = ROOT / "cells" / "fixtureless.toml"
WAIT_S = 60.0  # [s] --view-wait: the cell waits for this test's page however slow the machine


def test_run_with_view_serves_the_page_and_starts_the_cell_once_it_connected(
    tmp_path: Path,
) -> None:
    browser.require_browser()
    port = free_port_block(len(load_cell(CELL).devices) + 1)
    view_port = free_port_block(1)
    url = f"http://127.0.0.1:{view_port}/"
    report = tmp_path / "r.json"
    command = [
        sys.executable, "-m", "cellctl", "run", str(CELL), "--view", "--view-port", str(view_port),
        "--port", str(port), "--duration", "3", "--no-progress", "--no-compare-uncorrected",
        "--run-dir", str(tmp_path), "--report", str(report),
        "--view-wait", str(WAIT_S),  # a loaded machine's browser may take more than 3 s
    ]  # fmt: skip
    with browser.chromium() as driver:  # up before the command: its wait is for the page
        run = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            browser.wait_for(lambda: browser.answers(url), 30, "the viewer's server")
            driver.get(url)
            browser.wait_for(lambda: browser.arm_pixels(driver) > browser.ARM_PIXELS, 30, "the arm")
            browser.wait_for(lambda: "running" in browser.page_text(driver), 60, "the robot")
            _, log = run.communicate(timeout=120)
        finally:
            if run.poll() is None:
                run.kill()
                run.wait()
    assert "a page connected" in log, log
    assert log.index("a page connected") < log.index("robot starting"), log
    figures = json.loads(report.read_text())
    assert figures["ended_by"].startswith("duration"), figures
    assert figures["tip_error_rms_mm"] < 0.5


# What `cellctl run --view` does before its cell starts: serve, read the cell, start the viewer.
BEFORE_THE_CELL = """
import argparse, json, sys
from pathlib import Path
from cellctl.cli import run
server = run._serve(int(sys.argv[2]))
cell = run._load(argparse.Namespace(cell=Path(sys.argv[1]), task=None, port=int(sys.argv[3]),
                                    throws=None, throw=None, compare_uncorrected=None))
viewer = run._start_viewer(cell, server)
print("modules:", json.dumps(sorted(sys.modules)))
viewer.close()
"""
# Heavy and not needed by the page: their imports would take the CPU the page loads with.
NOT_BEFORE_THE_CELL = ("pinocchio", "scipy", "cellctl.devices.robot", "cellctl.control.arm_loop")


def test_the_viewer_starts_without_the_robots_servo_or_pinocchio() -> None:
    port = free_port_block(len(load_cell(CELL).devices) + 1)
    loaded = subprocess.run(
        [sys.executable, "-c", BEFORE_THE_CELL, str(CELL), str(free_port_block(1)), str(port)],
        capture_output=True, text=True, timeout=60, check=True,
    )  # fmt: skip
    line = next(line for line in loaded.stdout.splitlines() if line.startswith("modules:"))
    modules = set(json.loads(line.removeprefix("modules:")))
    assert "viser" in modules and "cellctl.view._viewer" in modules  # the test saw the viewer
    assert not modules & set(NOT_BEFORE_THE_CELL), sorted(modules & set(NOT_BEFORE_THE_CELL))
