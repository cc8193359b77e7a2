"""Calibrations: the tracker's source pose in the robot base, and its field distortion.

cal, report = calibrate_simulated_cell(arm, tracker_spec, X_BS_true, X_BW, progress=True)
save_calibration(cal, "tracker.json")
cal = load_calibration("tracker.json")
X_SR_corrected = cal.correct(X_SR)  # or cal.correction.correct(X_SR)
"""

from cellctl.calibration.collect import (
    CollectionPlan,
    CollectionSpec,
    collect_samples,
    plan_collection,
)
from cellctl.calibration.correction import DistortionCorrection
from cellctl.calibration.fit import calibrate_tracker
from cellctl.calibration.simulated import (
    X_TR_DEFAULT,
    CalibrationReport,
    calibrate_simulated_cell,
    default_collection,
)
from cellctl.calibration.tracker import (
    FitSettings,
    Residuals,
    TrackerCalibration,
    load_calibration,
    save_calibration,
)

__all__ = [
    "X_TR_DEFAULT",
    "CalibrationReport",
    "CollectionPlan",
    "CollectionSpec",
    "DistortionCorrection",
    "FitSettings",
    "Residuals",
    "TrackerCalibration",
    "calibrate_simulated_cell",
    "calibrate_tracker",
    "collect_samples",
    "default_collection",
    "load_calibration",
    "plan_collection",
    "save_calibration",
]
