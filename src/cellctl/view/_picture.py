"""What the viewer shows at one instant, whoever supplies it (the live bus or a recording)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from cellctl.bus.messages import Notice
from cellctl.geometry import Array
from cellctl.view._ink import InkTrace


class DeviceRow(NamedTuple):
    """One line of the device status panel."""

    device: str
    alive: bool | None  # its liveliness token is up (None: not known, e.g. in a replay)
    rate_hz: float | None  # [Hz] its loop rate from its last `status`; None: none seen
    age_s: float | None  # [s] now − the stamp of its newest sample; None: none seen
    finished: bool = False  # a rig that sent its summary: gone because it is done, not down


@dataclass
class Picture:
    """The cell at time `t` (cell clock [s]). Poses are in the robot base B; None: not known."""

    t: float
    q: Array | None = None  # (n,) [rad] measured joints
    X_BP: Array | None = None  # (4, 4) the palette's true pose (X_BW · X_WP)
    X_BP_estimate: Array | None = None  # (4, 4) the robot's estimate X_BP̂
    X_SR: Array | None = None  # (4, 4) the tracker's receiver in its source frame
    p_P: Array | None = None  # (3,) [m] the task's reference tip point in P
    pen_down: bool = False
    mode: str = ""  # the robot's mode ("" before one is seen)
    reason: str = ""
    devices: list[DeviceRow] = field(default_factory=list)
    error_t: Array = field(default_factory=lambda: np.empty(0))  # (M,) [s] cell clock
    error_mm: Array = field(default_factory=lambda: np.empty(0))  # (M,) [mm] tip error
    error_truth: bool = True  # the error is against the true palette (else the estimate)
    rigs: dict[str, dict[str, float]] = field(default_factory=dict)  # device: named values
    notices: dict[str, Notice] = field(default_factory=dict)  # device: its newest notice


class Source(Protocol):
    """Supplies pictures and the ink to the viewer's own thread."""

    ink: InkTrace

    def picture(self, now: float) -> Picture:
        """The cell as of the cell-clock time `now`; may update `ink`."""
        ...
