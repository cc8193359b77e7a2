"""Calibrations: the tracker's source pose in the robot base, and its field distortion.

cal, report = calibrate_simulated_cell(arm, tracker_spec, X_BS_true, X_BW, progress=True)
# (method="registration", the default: the marks on the source's housing touched first;
#  method="tracker": the tracker alone, X_BS off by the field's mean)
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
from cellctl.calibration.registration import (
    MARKS_S_DEFAULT,
    Registration,
    RegistrationSpec,
    TouchPlan,
    kabsch,
    plan_touches,
    registration_error_rms,
    touch_marks,
)
from cellctl.calibration.simulated import (
    METHODS,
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
    "MARKS_S_DEFAULT",
    "METHODS",
    "X_TR_DEFAULT",
    "CalibrationReport",
    "CollectionPlan",
    "CollectionSpec",
    "DistortionCorrection",
    "FitSettings",
    "Registration",
    "RegistrationSpec",
    "Residuals",
    "TouchPlan",
    "TrackerCalibration",
    "calibrate_simulated_cell",
    "calibrate_tracker",
    "collect_samples",
    "default_collection",
    "kabsch",
    "load_calibration",
    "plan_collection",
    "plan_touches",
    "registration_error_rms",
    "save_calibration",
    "touch_marks",
]
