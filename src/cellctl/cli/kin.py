"""`cellctl kin fk|ik`: forward and inverse kinematics from the command line (SI: m, rad)."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from cellctl.cli.arguments import finite_float
from cellctl.errors import UnreachableError
from cellctl.geometry import pitch_roll_target, rotation_angle
from cellctl.robots import load_arm


def register(sub: Any) -> None:
    p = sub.add_parser("kin", help="forward and inverse kinematics")
    ksub = p.add_subparsers(dest="kin_command", required=True, metavar="ACTION")
    fk = ksub.add_parser("fk", help="tool pose X_BT of joint angles θ1…θ5 [rad]")
    fk.add_argument("robot")
    fk.add_argument(
        "q", type=finite_float, nargs=5, metavar="Q", help="DH joint angles θ1…θ5 [rad]"
    )
    fk.add_argument("--deg", action="store_true", help="angles in degrees")
    fk.add_argument("--json", action="store_true", help="print JSON")
    fk.set_defaults(run=_fk)
    ik = ksub.add_parser(
        "ik", help="every joint solution within limits of a tip position, pitch and roll"
    )
    ik.add_argument("robot")
    ik.add_argument(
        "--xyz",
        type=finite_float,
        nargs=3,
        required=True,
        metavar=("X", "Y", "Z"),
        help="tip in B [m]",
    )
    ik.add_argument(
        "--pitch", type=finite_float, default=0.0, help="θ2+θ3+θ4: 0 points the tool down [rad]"
    )
    ik.add_argument("--roll", type=finite_float, default=0.0, help="θ5 about the approach [rad]")
    ik.add_argument(
        "--q-ref",
        type=finite_float,
        nargs=5,
        metavar="Q",
        help="sort solutions nearest to this [rad]",
    )
    ik.add_argument(
        "--deg", action="store_true", help="angles in degrees (pitch, roll, q-ref, output)"
    )
    ik.add_argument("--json", action="store_true", help="print JSON")
    ik.set_defaults(run=_ik)


def _fk(args: argparse.Namespace) -> int:
    arm = load_arm(args.robot)
    scale = math.pi / 180.0 if args.deg else 1.0
    q = np.array(args.q) * scale
    X = arm.fk(q)
    out = {
        "robot": arm.name,
        "q": q.tolist(),
        "within_limits": arm.within_limits(q),
        "position": X[:3, 3].tolist(),
        "pitch": float(q[1] + q[2] + q[3]),
        "roll": float(q[4]),
        "X_BT": X.tolist(),
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(
            f"tip [m]: {np.array2string(X[:3, 3], precision=6)}  "
            f"pitch {out['pitch']:.6f} rad  roll {q[4]:.6f} rad"
        )
        print(np.array2string(X, precision=6, suppress_small=True))
        if not out["within_limits"]:
            print("note: q is outside the joint limits")
    return 0


def _ik(args: argparse.Namespace) -> int:
    arm = load_arm(args.robot)
    scale = math.pi / 180.0 if args.deg else 1.0
    X = pitch_roll_target(np.array(args.xyz), args.pitch * scale, args.roll * scale)
    q_ref = None if args.q_ref is None else np.array(args.q_ref) * scale
    try:
        sol = arm.solve_ik(X, q_ref)
    except UnreachableError as exc:
        if args.json:
            print(
                json.dumps(
                    {"robot": arm.name, "error": str(exc), "reason": exc.reason.value}, indent=2
                )
            )
        else:
            print(f"unreachable: {exc}")
        return 3
    rows = []
    for q, branch in zip(sol.q, sol.branches, strict=True):
        Xq = arm.fk(q)
        rows.append(
            {
                "branch": branch,
                "q": (q / scale).tolist(),
                "position_error_m": float(np.linalg.norm(Xq[:3, 3] - X[:3, 3])),
                "orientation_error_rad": float(rotation_angle(Xq[:3, :3].T @ X[:3, :3])),
            }
        )
    if args.json:
        out = {
            "robot": arm.name,
            "units": "deg" if args.deg else "rad",
            "solutions": rows,
            "orientation_residual_rad": sol.orientation_residual,
        }
        print(json.dumps(out, indent=2))
    else:
        for r in rows:
            print(
                f"{r['branch']:<14} q = {np.array2string(np.array(r['q']), precision=6)}  "
                f"|Δp| = {r['position_error_m']:.2e} m"
            )
    return 0
