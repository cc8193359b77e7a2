"""The hybrid sensor vector: the tool tip in the palette frame P, and the pen's normal force.

The LPS head sees both the tip reflector (p_S, `tip_lps`) and the palette's reflectors (X_SR,
`lps`) at the same instants, so the tip in the palette frame

    p_P = X_PS · p_S,   X_SP = X_SR · X_RP

needs no calibration of where the head stands relative to the robot: that is what makes the
servo indifferent to the arm's model. The force sensor supplies the normal force; the newest
force sample at or before the LPS stamp is paired with it.

y = (x_P, y_P, z_P, f_n): the servo controls x_P, y_P by position and f_n by force (z_P, the
pen's compression depth, follows from the force); the Jacobian rows that map joint motion to y
are the hybrid Jacobian (`cellctl.control.sensor_hybrid`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cellctl.errors import CellctlError
from cellctl.geometry import Array, inverse
from cellctl.sensors.force import ForceSample
from cellctl.sensors.tip_lps import TipSample
from cellctl.sensors.tracker import TrackerSample


class SensorPairingError(CellctlError):
    """Samples that should describe one instant do not."""


class HybridSample(NamedTuple):
    stamp: float  # [s] the LPS instant all of it describes
    available: float  # [s] when the last of its parts reached the controller
    p_P: Array  # (3,) [m] the tip in the palette frame
    normal_force: float  # [N] the pen's force against the palette
    p_S: Array  # (3,) [m] the tip in the LPS frame (what the Jacobian estimator regresses)
    X_SP: Array  # (4, 4) [m] the palette in the LPS frame at the stamp


def hybrid_sample(
    tip: TipSample, palette: TrackerSample, X_RP: Array, force: ForceSample
) -> HybridSample:
    """Combine one tip and one palette sample of the same stamp with the latest force sample."""
    if abs(tip.stamp - palette.stamp) > 1e-9:
        raise SensorPairingError(
            f"hybrid_sample: tip stamp {tip.stamp:.6f} s and palette stamp "
            f"{palette.stamp:.6f} s differ; the LPS samples both at one instant"
        )
    if force.stamp > tip.stamp + 1e-9:
        raise SensorPairingError(
            f"hybrid_sample: force stamp {force.stamp:.6f} s is after the LPS stamp "
            f"{tip.stamp:.6f} s; pair the newest force sample at or before it"
        )
    X_SP = palette.X_SR @ X_RP
    X_PS = inverse(X_SP)
    p_P = X_PS[:3, :3] @ tip.p_S + X_PS[:3, 3]
    available = max(tip.available, palette.available, force.available)
    return HybridSample(tip.stamp, available, p_P, force.axial, np.array(tip.p_S), X_SP)
