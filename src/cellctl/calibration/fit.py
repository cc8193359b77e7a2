"""Tracker calibration: where the source S sits in the robot base B, and the field's distortion.

With the receiver R fixed on the tool T, each stop pairs the tool pose from the robot's own
encoders through FK, X_BT, with the tracker's averaged X_SR:

    D(X_SR_true) = X_SR,   X_SR_true = X_BS⁻¹ · X_BT · X_TR

D the field's distortion (a position error in S and a rotation of the receiver's axes, smooth
functions of where the receiver is). X_BS (the seed's unknown), X_TR (how the receiver was
mounted) and D are fitted together: Kabsch on positions for a start, a rigid fit, then both
with a polynomial D by nonlinear least squares (D enters linearly, so it is projected out and
only the 12 rigid parameters are iterated).

What the data cannot tell apart (the gauge): shifting the source by δ is the same as adding δ
to D's position error everywhere, and turning the receiver on its mount by η the same as adding
η to D's rotation error everywhere. No measurement through the tracker separates those. The fit
fixes the gauge by giving D zero mean over the calibration stops, position and rotation: X_BS's
position is then the true one plus the true distortion's mean over the volume (the composite
X_BS · D⁻¹(X_SR) that the cell uses does not depend on the gauge), and X_TR's rotation takes the
mean rotation error. The source's rotation is not in the gauge: turning it would turn the
measured orientations in S, which the tool's varied orientations tell from a rotation of the
receiver's axes.

With a registration (`calibration.registration`: the pen tip touched marks on the source's
housing, known in S), the position gauge is fixed by the marks instead: the correction's
position part keeps its constant (it carries the field's mean), so the stops say nothing more
about X_BS's position, and the marks' residuals X_BS·m_k − p_k [m] join the fit to say it.
X_BS's rotation still comes from the stops (0.001–0.008°; the marks alone give it to about
0.09°, and are outweighed). X_BS is then the true one, to the touches' noise; the composite
X_BS · D⁻¹(X_SR) is the same as without them. The rotation's gauge (X_TR against D's mean
rotation) is left as it was: no mark on the source tells how the receiver sits on the tool.

A share of the stops is held out of every fit: the residual reported is theirs.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from cellctl.calibration.collect import CollectionSpec
from cellctl.calibration.correction import DistortionCorrection, features, monomials
from cellctl.calibration.registration import Registration, kabsch
from cellctl.calibration.tracker import FitSettings, Residuals, TrackerCalibration
from cellctl.geometry import Array, inverse, rotation_angle, so3_exp, so3_log, transform


def log_batch(R: Array) -> Array:
    """Rotation vectors (N, 3) of rotation matrices (N, 3, 3), away from π."""
    angle = rotation_angle(R)
    vee = 0.5 * np.stack(
        [R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(angle < 1e-9, 1.0, angle / np.sin(angle))
    return np.asarray(vee * k[:, None])


def _pose(x: Array) -> Array:
    return transform(so3_exp(x[:3]), x[3:6])


def _pack(X: Array) -> Array:
    return np.concatenate([so3_log(X[:3, :3]), X[:3, 3]])


def stop_residuals(X_BS: Array, X_TR: Array, X_BT: Array, X_SR: Array) -> tuple[Array, Array]:
    """Position [m] (in S) and rotation-vector [rad] (in R: R_pred⁻¹·R_SR) errors (N, 3) of the
    measured X_SR against X_BS⁻¹·X_BT·X_TR."""
    predicted = inverse(X_BS) @ X_BT @ X_TR
    dp = X_SR[:, :3, 3] - predicted[:, :3, 3]
    dw = log_batch(np.swapaxes(predicted[:, :3, :3], 1, 2) @ X_SR[:, :3, :3])
    return dp, dw


def _rms(v: Array) -> float:
    return float(np.sqrt(np.mean(np.sum(v**2, axis=1))))


def calibrate_tracker(
    X_BT: Array,
    X_SR: Array,
    *,
    settings: FitSettings | None = None,
    collection: CollectionSpec | None = None,
    motion_seconds: float | None = None,
    registration: Registration | None = None,
) -> TrackerCalibration:
    """Fit X_BS, X_TR and the distortion from paired stops (N, 4, 4) (module doc); with a
    `registration`, X_BS's position from its touched marks and the correction free to carry
    the field's mean position error. `motion_seconds` [s] is the collection's (the
    registration's is added)."""
    s = settings or FitSettings()
    n_terms = len(monomials(s.degree))
    if X_BT.shape != X_SR.shape or X_BT.ndim != 3 or X_BT.shape[1:] != (4, 4):
        raise ValueError(f"need paired (N, 4, 4) stops, got {X_BT.shape} and {X_SR.shape}")
    k = max(round(1.0 / s.holdout), 2)
    test = np.arange(len(X_BT)) % k == k - 1
    train = ~test
    if train.sum() < 2 * n_terms or test.sum() < 3:
        raise ValueError(
            f"{len(X_BT)} stops ({train.sum()} fitted, {test.sum()} held out) cannot fit and "
            f"check a {n_terms}-term distortion field: need ≥ {2 * n_terms} fitted and ≥ 3 held out"
        )
    w = s.angle_weight_m
    BT, SR = X_BT[train], X_SR[train]

    # 1. A start: the receiver near the tool point, so its path in B is the tool's.
    R, t = kabsch(SR[:, :3, 3], BT[:, :3, 3])
    X_BS0 = transform(R, t)
    X_TR0 = np.mean([inverse(bt) @ X_BS0 @ sr for bt, sr in zip(BT, SR, strict=True)], axis=0)
    u, _, vt = np.linalg.svd(X_TR0[:3, :3])
    X_TR0 = transform(u @ vt, X_TR0[:3, 3])

    # 2. Rigid alone: the reference the correction is measured against.
    def rigid_cost(x: Array) -> Array:
        dp, dw = stop_residuals(_pose(x[:6]), _pose(x[6:]), BT, SR)
        return np.concatenate([dp.ravel(), w * dw.ravel()])

    x0 = np.concatenate([_pack(X_BS0), _pack(X_TR0)])
    rigid = least_squares(rigid_cost, x0, method="lm").x
    dp_r, dw_r = stop_residuals(_pose(rigid[:6]), _pose(rigid[6:]), X_BT[test], X_SR[test])

    # 3. Rigid and correction together. The rotation's correction has zero mean over the
    # fitted stops (X_TR's rotation takes its mean: the gauge no data here can fix); so has
    # the position's, unless the registration fixes the source's position instead.
    p_S = X_SR[:, :3, 3]
    center = 0.5 * (p_S[train].min(axis=0) + p_S[train].max(axis=0))
    half_size = np.maximum(0.5 * (p_S[train].max(axis=0) - p_S[train].min(axis=0)), 1e-3)
    F = features(p_S, center, half_size, s.degree)
    mean_f = F[train].mean(axis=0)
    G = (F - mean_f)[:, 1:]  # no constant: the gauge
    G_pinv = np.linalg.pinv(G[train])
    project_w = np.eye(int(train.sum())) - G[train] @ G_pinv
    if registration is None:
        P_pinv, project_p = G_pinv, project_w
        marks_S, marks_B = np.zeros((0, 3)), np.zeros((0, 3))
        start = rigid
    else:
        P_pinv = np.linalg.pinv(F[train])  # with the constant: the field's mean
        project_p = np.eye(int(train.sum())) - F[train] @ P_pinv
        marks_S, marks_B = registration.spec.marks, np.asarray(registration.touched_B)
        start = np.concatenate([_pack(registration.X_BS), rigid[6:]])

    def joint_cost(x: Array) -> Array:
        X_BS = _pose(x[:6])
        dp, dw = stop_residuals(X_BS, _pose(x[6:]), BT, SR)
        # [m] the marks, weighted as the stops' positions: the only word on the source's
        # position once the correction's constant is free
        dm = marks_S @ X_BS[:3, :3].T + X_BS[:3, 3] - marks_B
        return np.concatenate([(project_p @ dp).ravel(), w * (project_w @ dw).ravel(), dm.ravel()])

    joint = least_squares(joint_cost, start, method="lm").x
    X_BS, X_TR = _pose(joint[:6]), _pose(joint[6:])
    dp, dw = stop_residuals(X_BS, X_TR, BT, SR)
    cw = G_pinv @ dw  # (F − 1, 3)

    def full(c: Array) -> Array:  # fold the mean into the constant term
        return np.vstack([-(mean_f[1:] @ c)[None, :], c])

    position_coefs = full(G_pinv @ dp) if registration is None else P_pinv @ dp
    correction = DistortionCorrection(center, half_size, s.degree, position_coefs, full(cw))
    dp_t, dw_t = stop_residuals(X_BS, X_TR, X_BT[test], X_SR[test])
    fp, fw = correction.error_at(p_S[test])
    return TrackerCalibration(
        X_BS=X_BS,
        X_TR=X_TR,
        correction=correction,
        residuals=Residuals(
            position_mm=1e3 * _rms(dp_t - fp),
            angle_deg=float(np.degrees(_rms(dw_t - fw))),
            rigid_position_mm=1e3 * _rms(dp_r),
            rigid_angle_deg=float(np.degrees(_rms(dw_r))),
        ),
        stops=len(X_BT),
        held_out=int(test.sum()),
        fit=s,
        collection=collection,
        motion_seconds=_total_motion(motion_seconds, registration),
        registration=registration,
    )


def _total_motion(collection_s: float | None, registration: Registration | None) -> float | None:
    if registration is None or collection_s is None:
        return collection_s
    return collection_s + (registration.motion_seconds or 0.0)
