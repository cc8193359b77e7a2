"""The cell's tracker calibration: made once (`cellctl calibrate tracker CELL.toml`, or by the
first `cellctl run` that finds the file missing), then read by the robot device.

In a simulated cell the calibration first touches the marks on the source's housing with the
pen tip (the registration: X_BS's position), then runs the stop-and-go collection against the
same simulated tracker the tracker device runs (same spec, same seed: the same field), the
receiver on the tool, and compares what it found with the world's hidden truth. `method =
"tracker"` skips the touches (X_BS is then off by the field's mean, `calibration.fit`). A
real tracker would be calibrated the same way with the robot moving; that needs the robot's
driver, which does not exist yet.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from pathlib import Path
from typing import Any

from cellctl.calibration import (
    METHODS,
    calibrate_simulated_cell,
    load_calibration,
    save_calibration,
)
from cellctl.calibration.simulated import Method
from cellctl.cell.config import CellFile
from cellctl.devices.config import frame_to_list
from cellctl.devices.tracker import TrackerDeviceConfig, tracker_spec
from cellctl.errors import ConfigError
from cellctl.robots import load_arm

logger = logging.getLogger("cellctl.cell")


def calibrate_cell(
    cell: CellFile, *, progress: bool, path: Path | None = None, method: Method = "registration"
) -> dict[str, Any]:
    """Calibrate the cell's tracker and write the calibration file; return the figures.
    `method`: "registration" (the source's marks touched first) or "tracker" (alone)."""
    if method not in METHODS:
        raise ConfigError(f"calibration method {method!r}; valid: {', '.join(METHODS)}")
    target = path or cell.calibration
    if target is None:
        raise ConfigError(f"{cell.path} [cell].calibration: no calibration file named")
    tracker = TrackerDeviceConfig.from_mapping(cell.device_config("tracker"), "tracker")
    if tracker.sensor != "fastrak-sim":
        raise ConfigError(
            f"{cell.path} [tracker].sensor = {tracker.sensor!r}: only the simulated Fastrak can "
            "be calibrated for now (a real one needs the robot's driver to move the receiver)"
        )
    arm = load_arm(cell.robot)
    calibration, report = calibrate_simulated_cell(
        arm, tracker_spec(tracker), cell.X_BS, cell.X_BW, method=method, progress=progress
    )
    calibration = dataclasses.replace(calibration, simulated_world=simulated_world(cell))
    save_calibration(calibration, target)
    logger.info(
        "calibrated (%s): X_BS to %.2f mm / %.3f deg of the truth; %.3f mm RMS left (held "
        "out); %.0f s of motion; written to %s",
        report.method,
        report.X_BS_position_error_mm,
        report.X_BS_angle_error_deg,
        report.residual_rms_mm,
        report.motion_seconds,
        target,
    )
    return {"file": str(target), "made_now": True, **report._asdict()}


def simulated_world(cell: CellFile) -> str:
    """A digest of what a simulated calibration depends on: the true source pose and plotter
    frame, the tracker's spec (its field) and the robot."""
    tracker = cell.device_config("tracker")
    world = {
        "X_BS": frame_to_list(cell.X_BS),
        "X_BW": frame_to_list(cell.X_BW),
        "spec": tracker.get("spec", {}),
        "sensor": tracker.get("sensor", "fastrak-sim"),
        "robot": cell.robot,
    }
    return hashlib.sha256(json.dumps(world, sort_keys=True).encode()).hexdigest()[:16]


def ensure_calibration(cell: CellFile, *, progress: bool) -> dict[str, Any]:
    """The calibration's figures; made first if the cell names a file that is not there."""
    if cell.calibration is None:
        return {"file": None, "note": "no calibration named: X_BS taken as known exactly"}
    if not cell.calibration.exists():
        logger.info("no calibration at %s: calibrating the tracker first", cell.calibration)
        return calibrate_cell(cell, progress=progress)
    calibration = load_calibration(cell.calibration)
    if calibration.simulated_world and calibration.simulated_world != simulated_world(cell):
        logger.warning(
            "%s was made in another simulated world (the source's pose, the plotter's frame, the "
            "tracker's spec or the robot changed since): calibrating the tracker again",
            cell.calibration,
        )
        return {**calibrate_cell(cell, progress=progress), "remade": "the world changed"}
    return {
        "file": str(cell.calibration),
        "made_now": False,
        "method": calibration.method,
        "residual_rms_mm": calibration.residual_after_mm,
        "residual_rigid_only_rms_mm": calibration.residual_before_mm,
        "motion_seconds": calibration.motion_seconds,
        "stops": calibration.stops,
        "registration_residual_mm": None
        if calibration.registration is None
        else calibration.registration.residual_mm,
    }
