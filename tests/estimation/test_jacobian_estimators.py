"""The Jacobian estimators against the true arm's analytic Jacobian, on the simulated plant.

The plant is driven by the model's PD servo through small sinusoids on every joint (the
exploration the sensor-based run uses); a tip LPS with its noise samples the *miscalibrated*
arm's tip in a tilted LPS frame S at 200 Hz. The truth each estimate is held to is
R_SB · J_true(q): the perturbed arm's Jacobian at the plant's actual joint angles.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellctl.control.arm_loop import ArmLoop, ArmLoopConfig
from cellctl.estimation.jacobian_base import (
    JacobianEstimateError,
    JacobianEstimator,
    frobenius_error,
)
from cellctl.estimation.jacobian_model import ModelCorrectedJacobian
from cellctl.estimation.jacobian_recursive import BroydenJacobian, RlsJacobian
from cellctl.estimation.jacobian_window import WindowedJacobian
from cellctl.geometry import pitch_roll_target, rot_x, rot_z
from cellctl.robots import load_arm
from cellctl.sensors.tip_lps import SimulatedTipLps, TipLpsSpec
from cellctl.study.lps_drawing_truth import Miscalibration, TruthArm

AMPLITUDE = np.array([0.002, 0.002, 0.002, 0.006, 0.015])  # [rad]
FREQUENCY = np.array([5.3, 7.1, 8.9, 6.1, 9.7])  # [Hz]
R_SB = rot_z(0.4) @ rot_x(0.1)  # the LPS head's axes, tilted against the robot's
SAMPLE_TICKS = 5  # 1 kHz servo, 200 Hz LPS


@pytest.fixture(scope="module")
def recording() -> dict[str, np.ndarray]:
    """1.5 s of excited motion: encoder angles, measured tips in S, true Jacobians in S."""
    arm = load_arm("crs-a255")
    truth = TruthArm(arm.geometry)
    q0 = arm.ik(pitch_roll_target([0.40, 0.05, 0.06], 0.0, 0.0))[0]
    loop = ArmLoop(arm, q0, ArmLoopConfig())
    lps = SimulatedTipLps(TipLpsSpec(seed=3))
    w = 2 * math.pi * FREQUENCY
    t_s, qs, ps, Js = [], [], [], []
    for k in range(1, 1501):
        t = k * 1e-3
        ramp = min(1.0, t / 0.1)
        a = ramp * AMPLITUDE
        loop.tick(q0 + a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t))
        if k % SAMPLE_TICKS == 0:
            q_true = loop.plant.q
            t_s.append(t)
            qs.append(loop.plant.encoders())
            ps.append(lps.measure(t, R_SB @ truth.p_BT(q_true)).p_S)
            Js.append(R_SB @ truth.jacobian(q_true))
    return {"t": np.array(t_s), "q": np.array(qs), "p": np.array(ps), "J": np.array(Js)}


def _errors(est: JacobianEstimator, rec: dict[str, np.ndarray]) -> np.ndarray:
    out = []
    for q, p, J in zip(rec["q"], rec["p"], rec["J"], strict=True):
        est.update(q, p)
        out.append(frobenius_error(est.J, J))
    return np.array(out)


def test_windowed_least_squares_within_5_percent_after_1s(
    recording: dict[str, np.ndarray],
) -> None:
    errors = _errors(WindowedJacobian(np.zeros((3, 5)), window=80, stride=4), recording)
    after = errors[recording["t"] >= 1.0]
    assert after.max() < 0.05, f"windowed LS error after 1 s: max {after.max():.3f}"
    assert errors[recording["t"] < 0.2].max() > 0.5  # it did start from nothing


def test_rls_within_5_percent_after_1s(recording: dict[str, np.ndarray]) -> None:
    est = RlsJacobian(np.zeros((3, 5)), forgetting=0.98, stride=4)
    errors = _errors(est, recording)
    after = errors[recording["t"] >= 1.0]
    assert after.max() < 0.05, f"RLS error after 1 s: max {after.max():.3f}"
    assert est.estimate().trusted


def test_broyden_corrects_a_wrong_prior(recording: dict[str, np.ndarray]) -> None:
    # Broyden needs a starting Jacobian: the truth distorted by 30 % in scale and a 10° turn.
    J0 = 1.3 * rot_z(math.radians(10.0)) @ recording["J"][0]
    errors = _errors(BroydenJacobian(J0, gain=0.5, stride=4), recording)
    assert errors[0] > 0.3
    after = errors[recording["t"] >= 1.0]
    assert after.max() < 0.1, f"Broyden error after 1 s: max {after.max():.3f}"


def test_the_model_correction_beats_a_wrong_model(recording: dict[str, np.ndarray]) -> None:
    """The model puts the pen tip 15 mm short of where it is (a holder mounted off, what
    estimation is for): its Jacobian alone is about 4 % off; the corrected estimate, learning
    only the model's error from the motion, must end well inside that."""
    arm = load_arm("crs-a255")
    wrong = TruthArm(arm.geometry, Miscalibration(d5=0.002 - 0.015))

    def model(q: np.ndarray) -> np.ndarray:
        J: np.ndarray = R_SB @ wrong.jacobian(q)
        return J

    est = ModelCorrectedJacobian(np.zeros((3, 5)), stride=4, correction_window=200)
    est.set_model(model)
    errors, model_errors = [], []
    for q, p, J in zip(recording["q"], recording["p"], recording["J"], strict=True):
        est.update(q, p)
        errors.append(frobenius_error(est.J, J))
        model_errors.append(frobenius_error(model(q), J))
    after = recording["t"] >= 1.0
    e, e_model = np.array(errors)[after], np.array(model_errors)[after]
    assert e_model.min() > 0.03  # the model alone is wrong by more than the target's share
    assert e.max() < 0.5 * e_model.min(), f"corrected {e.max():.4f}, model {e_model.min():.4f}"


def test_the_model_correction_keeps_the_model_where_nothing_moves() -> None:
    """Only joints 1 and 2 move: columns 3–5 are the model's, 1–2 the data's."""
    rng = np.random.default_rng(2)
    J_true = rng.normal(size=(3, 5))
    J_model = J_true + 0.1 * rng.normal(size=(3, 5))
    est = ModelCorrectedJacobian(np.zeros((3, 5)), correction_window=100, ridge=1e-4)
    est.set_model(lambda q: J_model)
    for k in range(300):
        q = np.zeros(5)
        q[:2] = 0.01 * np.array([math.sin(0.3 * k), math.cos(0.23 * k)])
        report = est.update(q, J_true @ q)
    np.testing.assert_allclose(report.J[:, 2:], J_model[:, 2:], atol=1e-6)
    assert np.linalg.norm(report.J[:, :2] - J_true[:, :2]) < 0.02
    assert not report.trusted


@pytest.mark.parametrize(
    "make",
    [
        lambda J0: WindowedJacobian(J0, window=40, stride=4),
        lambda J0: RlsJacobian(J0, forgetting=0.98, stride=4, initial_covariance=1e6),
        lambda J0: BroydenJacobian(J0, stride=4),
    ],
    ids=["windowed", "rls", "broyden"],
)
def test_unexcited_joints_keep_the_prior_and_are_reported(make: object) -> None:
    """Only joints 1 and 2 move: columns 3–5 stay at the prior, and the report says so."""
    rng = np.random.default_rng(0)
    J_true = rng.normal(size=(3, 5))
    J0 = J_true + 0.1 * rng.normal(size=(3, 5))
    est = make(J0)  # type: ignore[operator]
    for k in range(200):
        q = np.zeros(5)
        q[:2] = 0.01 * np.array([math.sin(0.3 * k), math.cos(0.23 * k)])
        report = est.update(q, J_true @ q)
    np.testing.assert_allclose(report.J[:, 2:], J0[:, 2:], atol=1e-6)
    assert np.linalg.norm(report.J[:, :2] - J_true[:, :2]) < 0.02
    assert report.condition > 1e3 and not report.trusted
    assert report.excitation < 1e-6


def test_trust_needs_excitation_in_every_direction() -> None:
    rng = np.random.default_rng(1)
    J_true = rng.normal(size=(2, 3))
    est = WindowedJacobian(np.zeros((2, 3)), window=30, min_excitation=1e-3)
    assert not est.estimate().trusted  # nothing seen yet
    for _ in range(40):
        q = 0.01 * rng.normal(size=3)
        report = est.update(q, J_true @ q)
    assert report.trusted and report.condition < 10.0
    assert report.residual < 1e-12
    np.testing.assert_allclose(report.J, J_true, atol=1e-9)


def test_estimate_is_a_read_only_copy() -> None:
    est = RlsJacobian(np.ones((2, 2)))
    J = est.J
    with pytest.raises(ValueError, match="read-only"):
        J[0, 0] = 5.0


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: WindowedJacobian(np.zeros(3)), "J0 must be a finite"),
        (lambda: WindowedJacobian(np.zeros((2, 3)), window=0), "window"),
        (lambda: RlsJacobian(np.zeros((2, 3)), forgetting=1.5), "forgetting"),
        (lambda: BroydenJacobian(np.zeros((2, 3)), gain=0.0), "gain"),
        (lambda: BroydenJacobian(np.zeros((2, 3)), stride=0), "stride"),
        (lambda: WindowedJacobian(np.zeros((2, 3))).update(np.zeros(2), np.zeros(2)), "q must"),
        (
            lambda: WindowedJacobian(np.zeros((2, 3))).update(np.zeros(3), [np.nan, 0]),
            "f must",
        ),
        (lambda: frobenius_error(np.zeros((2, 2)), np.zeros((2, 3))), "shapes differ"),
        (
            lambda: ModelCorrectedJacobian(np.zeros((2, 3)), correction_window=0),
            "correction_window",
        ),
    ],
)
def test_bad_input_is_named(call: object, match: str) -> None:
    with pytest.raises(JacobianEstimateError, match=match):
        call()  # type: ignore[operator]
