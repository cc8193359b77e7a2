"""The tracker calibration — the source pose X_BS in the robot base, the receiver on the tool
X_TR, the field correction, the touched marks X_BS's position came from (if any), and what
they are worth — and its file (JSON, versioned).

`calibration.fit.calibrate_tracker` makes one from paired stops; `save_calibration` and
`load_calibration` keep it. Version 2 added "registration" (the marks in S, where they were
touched in B, the touch settings); version 1 files, written before, are still read (as
tracker-only calibrations). A malformed file is refused with a ConfigError naming the file and
the key.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from cellctl.calibration.collect import CollectionSpec
from cellctl.calibration.correction import DistortionCorrection, monomials
from cellctl.calibration.registration import Registration, RegistrationSpec
from cellctl.errors import ConfigError
from cellctl.geometry import Array, quaternion_from_rotation, transform_from_quaternion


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

    def __post_init__(self) -> None:
        if not 0 <= self.degree <= 5:
            raise ValueError(f"FitSettings.degree {self.degree}; valid: 0 to 5")
        if not self.angle_weight_m > 0.0:
            raise ValueError(f"FitSettings.angle_weight_m must be > 0, got {self.angle_weight_m}")
        if not 0.0 < self.holdout <= 0.5:
            raise ValueError(f"FitSettings.holdout must be in (0, 0.5], got {self.holdout}")


@dataclass(frozen=True)
class TrackerCalibration:
    X_BS: Array  # (4, 4) the source in the robot base: registered, or in the zero-mean gauge
    X_TR: Array  # (4, 4) the receiver on the tool
    correction: DistortionCorrection | None
    residuals: Residuals
    stops: int  # paired samples used (fitted + held out)
    held_out: int
    fit: FitSettings = field(default_factory=FitSettings)
    collection: CollectionSpec | None = None  # how the stops were taken, if known
    motion_seconds: float | None = None  # [s] the collection's robot motion, if known
    source: str = ""  # what was calibrated (a cell file, a tracker), free text
    # A digest of the simulated world the stops were taken in ("" for a real cell): a run in a
    # world changed since (the source moved, another field) must not use it.
    simulated_world: str = ""
    registration: Registration | None = None  # the touched marks X_BS's position came from

    @property
    def method(self) -> str:
        """ "registration" (X_BS's position from the touched marks, the correction carrying the
        field's mean) or "tracker" (the tracker alone: X_BS in the zero-mean gauge)."""
        return "tracker" if self.registration is None else "registration"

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
        registered = (
            {}
            if self.registration is None
            else {"registration_residual_mm": self.registration.residual_mm}
        )
        return {
            **registered,
            "residual_rms_mm": self.residuals.position_mm,
            "residual_rigid_only_rms_mm": self.residuals.rigid_position_mm,
            "residual_rms_deg": self.residuals.angle_deg,
            "residual_rigid_only_rms_deg": self.residuals.rigid_angle_deg,
        }

    def correct(self, X_SR: Array) -> Array:
        """X_SR with the field correction applied (unchanged without one)."""
        return X_SR if self.correction is None else self.correction.correct(X_SR)


# -- the file --------------------------------------------------------------------------------

KIND = "cellctl tracker calibration"
VERSION = 2  # 2 added "registration"; version 1 files (without it) are still read
READS = (1, 2)
FRAMES = (
    "X_AB is frame B's pose in frame A; B robot base, S tracker source, T tool tip, R receiver. "
    "Positions [m], quaternions (x, y, z, w). The correction's monomials are over "
    "(p_S − center_S_m) / half_size_m, clamped to ±1; it subtracts Σ coef·monomial from the "
    "position (in S) and turns the orientation by −Σ coef·monomial (a rotation vector in R). "
    "registration (if not null): marks_S_m the housing's fiducial marks in S, touched_B_m where "
    "the pen tip found each in B; X_BS's position was fitted to them."
)
_TOP_KEYS = (
    "kind",
    "version",
    "frames",
    "source",
    "simulated_world",
    "X_BS",
    "X_TR",
    "correction",
    "residuals",
    "fit",
    "collection",
    "motion_seconds",
    "registration",
)


def save_calibration(cal: TrackerCalibration, path: str | Path) -> Path:
    """Write the calibration as JSON (atomically: a partial file never replaces a good one)."""
    path = Path(path)
    doc: dict[str, Any] = {
        "kind": KIND,
        "version": VERSION,
        "frames": FRAMES,
        "source": cal.source,
        "simulated_world": cal.simulated_world,
        "X_BS": _frame_doc(cal.X_BS),
        "X_TR": _frame_doc(cal.X_TR),
        "correction": None if cal.correction is None else _correction_doc(cal.correction),
        "residuals": {
            "position_rms_mm": cal.residuals.position_mm,
            "angle_rms_deg": cal.residuals.angle_deg,
            "rigid_position_rms_mm": cal.residuals.rigid_position_mm,
            "rigid_angle_rms_deg": cal.residuals.rigid_angle_deg,
            "stops": cal.stops,
            "held_out": cal.held_out,
        },
        "fit": dataclasses.asdict(cal.fit),
        "collection": None if cal.collection is None else _collection_doc(cal.collection),
        "motion_seconds": cal.motion_seconds,
        "registration": None if cal.registration is None else _registration_doc(cal.registration),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def load_calibration(path: str | Path) -> TrackerCalibration:
    """Read a calibration file; a ConfigError names the file and the key of anything wrong."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the calibration file: {exc.strerror}") from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not JSON: {exc}") from exc
    r = _Reader(str(path))
    top = r.table(doc, "")
    unknown = sorted(set(top) - set(_TOP_KEYS))
    if unknown:
        raise ConfigError(
            f"{path}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(_TOP_KEYS)}"
        )
    if r.get(top, "kind") != KIND:
        raise ConfigError(f"{path}: kind: {top.get('kind')!r}, need {KIND!r}")
    version = r.integer(top, "version")
    if version not in READS:
        raise ConfigError(
            f"{path}: version {version}: this cellctl reads versions {', '.join(map(str, READS))}"
        )
    if version == 1 and "registration" in top:
        raise ConfigError(f"{path}: registration: not in a version 1 file (version 2 has it)")
    res = r.table(r.get(top, "residuals"), "residuals")
    residuals = Residuals(
        position_mm=r.number(res, "position_rms_mm", "residuals."),
        angle_deg=r.number(res, "angle_rms_deg", "residuals."),
        rigid_position_mm=r.number(res, "rigid_position_rms_mm", "residuals."),
        rigid_angle_deg=r.number(res, "rigid_angle_rms_deg", "residuals."),
    )
    fit = r.table(r.get(top, "fit"), "fit")
    try:
        settings = FitSettings(
            degree=r.integer(fit, "degree", "fit."),
            angle_weight_m=r.number(fit, "angle_weight_m", "fit."),
            holdout=r.number(fit, "holdout", "fit."),
        )
    except ValueError as exc:
        raise ConfigError(f"{path}: fit: {exc}") from exc
    correction = top.get("correction")
    collection = top.get("collection")
    motion = top.get("motion_seconds")
    registration = top.get("registration")
    source, world = top.get("source", ""), top.get("simulated_world", "")
    for key, value in (("source", source), ("simulated_world", world)):
        if not isinstance(value, str):
            raise ConfigError(f"{path}: {key}: need a string, got {value!r}")
    return TrackerCalibration(
        X_BS=r.frame(r.get(top, "X_BS"), "X_BS"),
        X_TR=r.frame(r.get(top, "X_TR"), "X_TR"),
        correction=None if correction is None else r.correction(correction),
        residuals=residuals,
        stops=r.integer(res, "stops", "residuals."),
        held_out=r.integer(res, "held_out", "residuals."),
        fit=settings,
        collection=None if collection is None else r.collection(collection),
        motion_seconds=None if motion is None else r.number(top, "motion_seconds"),
        source=source,
        registration=None if registration is None else r.registration(registration),
        simulated_world=world,
    )


def _frame_doc(X: Array) -> dict[str, list[float]]:
    return {
        "xyz_m": [float(v) for v in X[:3, 3]],
        "quaternion_xyzw": list(quaternion_from_rotation(X[:3, :3])),
    }


def _correction_doc(c: DistortionCorrection) -> dict[str, Any]:
    return {
        "degree": c.degree,
        "center_S_m": [float(v) for v in c.center],
        "half_size_m": [float(v) for v in c.half_size],
        "monomials": [list(m) for m in monomials(c.degree)],
        "position_coefs_m": np.asarray(c.position_coefs, dtype=float).tolist(),
        "angle_coefs_rad": np.asarray(c.angle_coefs, dtype=float).tolist(),
    }


def _collection_doc(c: CollectionSpec) -> dict[str, Any]:
    d = dataclasses.asdict(c)
    return {
        "center_B_m": list(d.pop("center_B")),
        "half_size_m": list(d.pop("half_size")),
        **d,
    }


def _registration_doc(reg: Registration) -> dict[str, Any]:
    d = dataclasses.asdict(reg.spec)
    return {
        "marks_S_m": [list(m) for m in d.pop("marks_S")],
        "touched_B_m": np.asarray(reg.touched_B, dtype=float).tolist(),
        "residual_rms_mm": reg.residual_mm,  # for the reader; recomputed on load
        "motion_seconds": reg.motion_seconds,
        **d,
    }


class _Reader:
    """Typed reads from a parsed document; errors name the file and the key."""

    def __init__(self, where: str) -> None:
        self.where = where

    def fail(self, key: str, problem: str) -> ConfigError:
        return ConfigError(f"{self.where}: {key}: {problem}")

    def table(self, value: object, key: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(key or "(top level)", f"need a table (JSON object), got {value!r}")
        return value

    def get(self, table: dict[str, Any], key: str, prefix: str = "") -> Any:
        if key not in table:
            raise self.fail(prefix + key, "missing")
        return table[key]

    def number(self, table: dict[str, Any], key: str, prefix: str = "") -> float:
        v = self.get(table, key, prefix)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(prefix + key, f"need a finite number, got {v!r}")
        return float(v)

    def integer(self, table: dict[str, Any], key: str, prefix: str = "") -> int:
        v = self.get(table, key, prefix)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(prefix + key, f"need an integer, got {v!r}")
        return v

    def array(self, table: dict[str, Any], key: str, shape: tuple[int, ...], prefix: str) -> Array:
        v = self.get(table, key, prefix)
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise self.fail(prefix + key, f"need numbers of shape {shape}, got {v!r}") from None
        if a.shape != shape or _has_bool(v):
            raise self.fail(prefix + key, f"need numbers of shape {shape}, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise self.fail(prefix + key, "has a value that is not finite")
        return a

    def frame(self, value: object, key: str) -> Array:
        t = self.table(value, key)
        xyz = self.array(t, "xyz_m", (3,), key + ".")
        q = self.array(t, "quaternion_xyzw", (4,), key + ".")
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > 1e-6:
            raise self.fail(key + ".quaternion_xyzw", f"not a unit quaternion (norm {norm:.6g})")
        return transform_from_quaternion(q, xyz)

    def correction(self, value: object) -> DistortionCorrection:
        t = self.table(value, "correction")
        p = "correction."
        degree = self.integer(t, "degree", p)
        if not 0 <= degree <= 5:
            raise self.fail(p + "degree", f"{degree}; valid: 0 to 5")
        terms = monomials(degree)
        listed = self.get(t, "monomials", p)
        if listed != [list(m) for m in terms]:
            raise self.fail(p + "monomials", f"not the {len(terms)} monomials of degree {degree}")
        half = self.array(t, "half_size_m", (3,), p)
        if not np.all(half > 0.0):
            raise self.fail(p + "half_size_m", f"must be > 0, got {half.tolist()}")
        return DistortionCorrection(
            center=self.array(t, "center_S_m", (3,), p),
            half_size=half,
            degree=degree,
            position_coefs=self.array(t, "position_coefs_m", (len(terms), 3), p),
            angle_coefs=self.array(t, "angle_coefs_rad", (len(terms), 3), p),
        )

    def collection(self, value: object) -> CollectionSpec:
        t = self.table(value, "collection")
        p = "collection."
        names = {f.name for f in dataclasses.fields(CollectionSpec)} - {"center_B", "half_size"}
        valid = {"center_B_m", "half_size_m", *names}
        unknown = sorted(set(t) - valid)
        if unknown:
            raise self.fail(p + unknown[0], f"unknown; valid: {', '.join(sorted(valid))}")
        c = self.array(t, "center_B_m", (3,), p)
        h = self.array(t, "half_size_m", (3,), p)
        kwargs: dict[str, Any] = {
            n: self.integer(t, n, p) if n in ("stops", "seed") else self.number(t, n, p)
            for n in names
        }
        try:
            return CollectionSpec(
                center_B=(float(c[0]), float(c[1]), float(c[2])),
                half_size=(float(h[0]), float(h[1]), float(h[2])),
                **kwargs,
            )
        except ValueError as exc:
            raise ConfigError(f"{self.where}: collection: {exc}") from exc

    def registration(self, value: object) -> Registration:
        t = self.table(value, "registration")
        p = "registration."
        valid = {"marks_S_m", "touched_B_m", "residual_rms_mm", "motion_seconds"}
        valid |= set(_REGISTRATION_SPEC)
        unknown = sorted(set(t) - valid)
        if unknown:
            raise self.fail(p + unknown[0], f"unknown; valid: {', '.join(sorted(valid))}")
        marks = self.get(t, "marks_S_m", p)
        n = len(marks) if isinstance(marks, list) else 0
        if n < 3:
            raise self.fail(p + "marks_S_m", f"need ≥ 3 points (x, y, z) [m], got {marks!r}")
        marks_S = self.array(t, "marks_S_m", (n, 3), p)
        touched = self.array(t, "touched_B_m", (n, 3), p)
        motion = t.get("motion_seconds")
        try:
            spec = RegistrationSpec(
                marks_S=tuple((float(a), float(b), float(c)) for a, b, c in marks_S),
                **{n_: self.number(t, n_, p) for n_ in _REGISTRATION_SPEC},
            )
        except ValueError as exc:
            raise ConfigError(f"{self.where}: registration: {exc}") from exc
        self.number(t, "residual_rms_mm", p)
        return Registration(
            spec, touched, None if motion is None else self.number(t, "motion_seconds", p)
        )


_REGISTRATION_SPEC = tuple(
    f.name for f in dataclasses.fields(RegistrationSpec) if f.name != "marks_S"
)


def _has_bool(v: object) -> bool:
    if isinstance(v, bool):
        return True
    return isinstance(v, list) and any(_has_bool(x) for x in v)
