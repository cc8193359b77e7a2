"""The cell's tracker calibration: made once (`cellctl calibrate tracker CELL.toml`, or by the
first `cellctl run` that finds the file missing), then read by the robot device."""

from __future__ import annotations

import logging
from typing import Any

from cellctl.cell.config import CellFile

logger = logging.getLogger("cellctl.cell")


def ensure_calibration(cell: CellFile, *, progress: bool) -> dict[str, Any]:
    if cell.calibration is None:
        return {"file": None, "note": "no calibration named: X_BS taken as known exactly"}
    raise NotImplementedError("calibration files: landing with the calibration work")
