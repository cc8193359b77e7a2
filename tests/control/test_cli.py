"""The `cellctl` command, in-process through cellctl.cli.main, and once through the installed
entry point."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from cellctl.cli import main
from cellctl.robots import ROBOTS_DIR, Arm

FK_Q = [0.0, -1.0, 1.2, -0.2, 0.0]  # [rad]
IK_XYZ = np.array([0.35, 0.1, 0.05])  # [m]


def run_json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, dict]:
    code = main(argv)
    return code, json.loads(capsys.readouterr().out)


# --- kin fk -------------------------------------------------------------------------------------


def test_kin_fk_json_is_the_arms_forward_kinematics(
    arm: Arm, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out = run_json(capsys, ["kin", "fk", "crs-a255", *map(str, FK_Q), "--json"])
    assert code == 0
    X = arm.fk(np.array(FK_Q))
    np.testing.assert_allclose(np.array(out["X_BT"]), X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["position"], X[:3, 3], rtol=0, atol=1e-12)
    assert out["robot"] == "crs-a255"
    assert out["within_limits"] is True
    assert out["pitch"] == pytest.approx(FK_Q[1] + FK_Q[2] + FK_Q[3], abs=1e-12)
    assert out["roll"] == FK_Q[4]
    R = np.array(out["X_BT"])[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)  # a rotation
    # Pitch 0 points the approach axis (tool z) straight down.
    np.testing.assert_allclose(R[:, 2], [0.0, 0.0, -1.0], atol=1e-12)


def test_kin_fk_in_degrees_is_the_same_pose(arm: Arm, capsys: pytest.CaptureFixture[str]) -> None:
    deg = [str(math.degrees(x)) for x in FK_Q]
    code, out = run_json(capsys, ["kin", "fk", "crs-a255", *deg, "--deg", "--json"])
    assert code == 0
    np.testing.assert_allclose(out["X_BT"], arm.fk(np.array(FK_Q)), atol=1e-12)


def test_kin_fk_flags_a_pose_outside_the_limits(capsys: pytest.CaptureFixture[str]) -> None:
    code, out = run_json(capsys, ["kin", "fk", "crs-a255", "0", "0.5", "0", "0", "0", "--json"])
    assert code == 0
    assert out["within_limits"] is False  # the shoulder's upper limit is 0


# --- kin ik -------------------------------------------------------------------------------------


def test_kin_ik_json_solutions_reach_the_target(
    arm: Arm, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["kin", "ik", "crs-a255", "--xyz", *map(str, IK_XYZ), "--pitch", "0", "--roll", "0.3"]
    code, out = run_json(capsys, [*argv, "--json"])
    assert code == 0
    assert out["orientation_residual_rad"] == 0.0
    assert out["units"] == "rad"
    assert len(out["solutions"]) >= 1
    for sol in out["solutions"]:
        assert sol["position_error_m"] < 1e-9
        assert sol["orientation_error_rad"] < 1e-9
        q = np.array(sol["q"])
        assert arm.within_limits(q)
        X = arm.fk(q)  # checked here, not taken from the CLI's own numbers
        np.testing.assert_allclose(X[:3, 3], IK_XYZ, rtol=0, atol=1e-9)
        np.testing.assert_allclose(X[:3, 2], [0.0, 0.0, -1.0], atol=1e-9)  # pitch 0: down
        assert q[1] + q[2] + q[3] == pytest.approx(0.0, abs=1e-9)
        assert q[4] == pytest.approx(0.3, abs=1e-9)
        assert q[0] == pytest.approx(math.atan2(IK_XYZ[1], IK_XYZ[0]), abs=1e-9)
    branches = [s["branch"] for s in out["solutions"]]
    assert len(set(branches)) == len(branches)


@pytest.mark.parametrize(
    "argv",
    [
        ["kin", "ik", "crs-a255", "--xyz", "nan", "0", "0"],
        ["kin", "ik", "crs-a255", "--xyz", "0.3", "0.1", "0.2", "--roll", "inf"],
        [
            "kin",
            "ik",
            "crs-a255",
            "--xyz",
            "0.3",
            "0.1",
            "0.2",
            "--q-ref",
            "nan",
            "0",
            "0",
            "0",
            "0",
        ],
        ["kin", "fk", "crs-a255", "nan", "0", "0", "0", "0"],
    ],
)
def test_kin_refuses_a_non_finite_number_by_its_argument(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    """Before, fk printed a NaN pose with exit code 0 and ik raised from deep in the solver."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert "is not finite" in capsys.readouterr().err


def test_kin_ik_unreachable_exits_3_with_the_reason(
    arm: Arm, capsys: pytest.CaptureFixture[str]
) -> None:
    far = [1.5, 0.0, 0.3]  # [m] beyond a2 + a3 + d5 = 0.56 m from the shoulder
    code, out = run_json(capsys, ["kin", "ik", "crs-a255", "--xyz", *map(str, far), "--json"])
    assert code == 3
    assert out["reason"] == "beyond reach"
    assert out["robot"] == "crs-a255"
    assert "unreachable" in out["error"]


def test_kin_ik_unreachable_without_json_says_so(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["kin", "ik", "crs-a255", "--xyz", "1.5", "0", "0.3"])
    assert code == 3
    assert "beyond reach" in capsys.readouterr().out


# --- robot urdf ---------------------------------------------------------------------------------


def test_robot_urdf_file_loads_in_pinocchio_as_the_same_arm(
    arm: Arm, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "crs-a255.urdf"
    assert main(["robot", "urdf", "crs-a255", "-o", str(path)]) == 0
    assert path.stat().st_size > 0
    model = pin.buildModelFromUrdf(str(path))
    assert model.nq == 5 and model.nv == 5
    np.testing.assert_allclose(model.lowerPositionLimit, arm.lower)
    np.testing.assert_allclose(model.upperPositionLimit, arm.upper)
    data = model.createData()
    tool = model.getFrameId("tool")
    rng = np.random.default_rng(3)
    bare = arm.model.copy()  # URDF has no rotor inertia: compare the links alone
    bare.armature = np.zeros(5)
    for _ in range(5):
        q = rng.uniform(arm.lower, arm.upper)
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[tool].homogeneous, arm.fk(q), atol=1e-12)
        M_urdf = pin.crba(model, data, q)
        M_bare = pin.crba(bare, bare.createData(), q)
        np.testing.assert_allclose(np.triu(M_urdf), np.triu(M_bare), atol=1e-12)
        np.testing.assert_allclose(
            pin.computeGeneralizedGravity(model, data, q),
            pin.computeGeneralizedGravity(arm.model, arm.model.createData(), q),
            atol=1e-12,
        )


def test_robot_urdf_to_stdout(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robot", "urdf", "crs-a255"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("<?xml")
    assert text.count('type="revolute"') == 5


# --- errors -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["robot", "urdf", "no-such-arm"],
        ["kin", "fk", "no-such-arm", "0", "0", "0", "0", "0"],
        ["kin", "ik", "no-such-arm", "--xyz", "0.3", "0", "0.1"],
    ],
)
def test_unknown_robot_exits_2_and_lists_the_known_ones(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "no-such-arm" in err
    known = sorted(p.stem for p in ROBOTS_DIR.glob("*.toml"))
    assert "crs-a255" in known
    assert f"known: {', '.join(known)}" in err
    assert "Traceback" not in err


# --- bench (smoke) ------------------------------------------------------------------------------


def test_bench_kin_prints_its_table(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["bench", "kin", "--batch", "2000", "--calls", "50", "--dls-targets", "10"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    for row in (
        "fk single (arm.fk)",
        "fk single (pinocchio baseline)",
        "fk batched ×2,000",
        "jacobian single (arm.jacobian)",
        "jacobian batched ×2,000",
        "ik single, all branches (analytic)",
        "ik batched ×2,000",
        "ik single (DLS numerical baseline)",
        "DLS baseline:",
    ):
        assert row in out, row
    assert "median µs" in out


def test_bench_servo_prints_its_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "servo", "--seconds", "0.05"]) == 0
    out = capsys.readouterr().out
    for row in (
        "servo tick: encoders + PD + plant step",
        "encoders (quantize)",
        "PD + inertia/gravity/friction feedforward",
        "plant step (friction, stiction, ABA)",
        "ruckig setpoint update",
        "bare pinocchio ABA call",
        "real-time factor",
    ):
        assert row in out, row


# --- demo ---------------------------------------------------------------------------------------


def test_demo_ellipse_writes_its_figures_and_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fig, png = tmp_path / "fig.json", tmp_path / "run.png"
    argv = ["demo", "ellipse", "--laps", "0.5", "--json", str(fig), "--plot", str(png)]
    assert main(argv) == 0
    assert "tip error RMS" in capsys.readouterr().out
    figures = json.loads(fig.read_text())
    assert figures["laps"] == 0.5 and figures["rate_hz"] == 1000.0
    assert 0.0 < figures["rms_mm"] <= figures["max_mm"] < 1.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_demo_ellipse_short_run_reports_instead_of_crashing(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """`cellctl demo ellipse --laps 0.2` is a valid request (0.8 s of drawing). It should print
    its figures or a cellctl error; today the figures are taken over the samples after the 1 s
    settle window, which is empty, and np.percentile raises IndexError out of main."""
    code = main(["demo", "ellipse", "--laps", "0.2"])
    assert code in (0, 2)


# --- the installed entry point ------------------------------------------------------------------


def test_installed_cellctl_entry_point_runs(arm: Arm) -> None:
    exe = Path(sys.executable).with_name("cellctl")
    assert exe.exists(), f"no console script next to {sys.executable}"
    proc = subprocess.run(
        [str(exe), "kin", "fk", "crs-a255", "0", "-1", "1.2", "-0.2", "0", "--json"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    np.testing.assert_allclose(out["X_BT"], arm.fk(np.array(FK_Q)), atol=1e-12)
