"""The tracker calibration — the source pose X_BS in the robot base, the receiver on the tool
X_TR, the field correction, and what they are worth — and its file (JSON, versioned).

`calibration.fit.calibrate_tracker` makes one from paired stops; `save_calibration` and
`load_calibration` keep it. A malformed file is refused with a ConfigError naming the file and
the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

from cellctl.calibration.collect import CollectionSpec
from cellctl.calibration.correction import DistortionCorrection
from cellctl.geometry import Array


class Residuals(NamedTuple):
    """RMS residuals on the held-out stops."""

    position_mm: float  # [mm] 3-D, after the correction
    angle_deg: float  # [deg] after the correction
    rigid_position_mm: float  # [mm] a rigid fit alone (no correction)
    rigid_angle_deg: float  # [deg]


@dataclass(frozen=True)
class FitSettings:
    """How the calibration was fitted."""

    degree: int = 3  # of the correction's polynomial
    angle_weight_m: float = 0.15  # [m/rad] orientation residuals against position ones
    holdout: float = 0.25  # share of the stops kept out of the fit, to report on


@dataclass(frozen=True)
class TrackerCalibration:
    X_BS: Array  # (4, 4) the source in the robot base, in the zero-mean gauge (module doc)
    X_TR: Array  # (4, 4) the receiver on the tool
    correction: DistortionCorrection | None
    residuals: Residuals
    stops: int  # paired samples used (fitted + held out)
    held_out: int
    fit: FitSettings = field(default_factory=FitSettings)
    collection: CollectionSpec | None = None  # how the stops were taken, if known
    motion_seconds: float | None = None  # [s] the collection's robot motion, if known

    @property
    def residual_after_mm(self) -> float:
        return self.residuals.position_mm

    @property
    def residual_before_mm(self) -> float:
        return self.residuals.rigid_position_mm

    @property
    def residual_angle_after_deg(self) -> float:
        return self.residuals.angle_deg

    @property
    def residual_angle_before_deg(self) -> float:
        return self.residuals.rigid_angle_deg

    def report(self) -> dict[str, float]:
        return {
            "residual_rms_mm": self.residuals.position_mm,
            "residual_rigid_only_rms_mm": self.residuals.rigid_position_mm,
            "residual_rms_deg": self.residuals.angle_deg,
            "residual_rigid_only_rms_deg": self.residuals.rigid_angle_deg,
        }

    def correct(self, X_SR: Array) -> Array:
        """X_SR with the field correction applied (unchanged without one)."""
        return X_SR if self.correction is None else self.correction.correct(X_SR)
