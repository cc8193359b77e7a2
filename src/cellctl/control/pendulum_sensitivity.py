"""How the stabilisers' figures move with the disturbance model (`cellctl.dynamics.
cart_pole_disturbance`): the campaign's stabilise trials at a few disturbance levels and seeds,
as the markdown table of docs/pendulum.md ("Disturbed").

    python -m cellctl.control.pendulum_sensitivity            # 3 levels × 3 seeds, about 70 s
    python -m cellctl.control.pendulum_sensitivity --seeds 1 --json

Per level, tip-mass case and stabiliser: in how many seeds the stabiliser held its 30 s, in how
many the cart touched a rail end, and the median over the seeds that held of `mse_cart_m`,
`mse_angle_rad` (the reading's, the thesis's definition) and the true angle's MSE.
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections.abc import Sequence
from typing import Any

from cellctl.control.pendulum_campaign import (
    STABILISER_METHODS,
    THESIS_MSE,
    CampaignSpec,
    run_campaign,
)
from cellctl.dynamics.cart_pole_disturbance import CartPoleDisturbance

LEVELS = {  # name: (cart force rms [N], pendulum torque rms [N·m]); see the model's docstring
    "low": (0.5, 0.5e-3),
    "medium": (1.0, 1.0e-3),
    "high": (2.0, 2.0e-3),
}


def level(name: str, seed: int) -> CartPoleDisturbance:
    force, torque = LEVELS[name]
    return CartPoleDisturbance(cart_force_rms=force, pendulum_torque_rms=torque, seed=seed)


def sensitivity(
    levels: Sequence[str] = tuple(LEVELS),
    seeds: Sequence[int] = (0, 1, 2),
    spec: CampaignSpec | None = None,
) -> list[dict[str, Any]]:
    """One row per (level, case, stabiliser), each over `seeds`."""
    spec = spec or CampaignSpec(swing_ups=(), tip_mass_changes=(0.0, -0.050))
    rows: dict[tuple[str, str, str], dict[str, Any]] = {}
    for name in levels:
        for seed in seeds:
            report = run_campaign(spec, disturbance=level(name, seed))
            for case, c in report["cases"].items():
                for stab in c["held"]:
                    row = rows.setdefault(
                        (name, case, stab),
                        {"level": name, "case": case, "stabiliser": stab, "seeds": 0,
                         "held": 0, "rail_contact": 0, "mse_cart_m": [], "mse_angle_rad": [],
                         "mse_angle_rad_true": []},
                    )  # fmt: skip
                    row["seeds"] += 1
                    row["rail_contact"] += bool(c["rail_contact"][f"stabilise:{stab}"])
                    if c["held"][stab]:
                        row["held"] += 1
                        for k in ("mse_cart_m", "mse_angle_rad", "mse_angle_rad_true"):
                            row[k].append(c[k][stab])
    out = []
    for row in rows.values():
        for k in ("mse_cart_m", "mse_angle_rad", "mse_angle_rad_true"):
            row[k] = statistics.median(row[k]) if row[k] else None
        out.append(row)
    return out


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    head = (
        "| level | case | stabiliser | held | rail contact | mse_cart_m | mse_angle_rad "
        "| true angle | thesis mse_angle_rad |\n|---|---|---|---|---|---|---|---|---|\n"
    )

    def fmt(v: float | None) -> str:
        return "—" if v is None else f"{v:.3g}"

    lines = []
    for r in rows:
        n = r["seeds"]
        force, torque = LEVELS[r["level"]]
        lines.append(
            f"| {r['level']} ({force:g} N, {torque * 1e3:g} mN·m) | {r['case']} "
            f"| {r['stabiliser'].upper()} | {r['held']}/{n} | {r['rail_contact']}/{n} "
            f"| {fmt(r['mse_cart_m'])} | {fmt(r['mse_angle_rad'])} "
            f"| {fmt(r['mse_angle_rad_true'])} | {THESIS_MSE[r['stabiliser']][1]:.3g} |"
        )
    return head + "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m cellctl.control.pendulum_sensitivity")
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0 … N−1 per level (3)")
    parser.add_argument("--levels", nargs="+", choices=tuple(LEVELS), default=tuple(LEVELS))
    parser.add_argument(
        "--stabilisers", nargs="+", choices=STABILISER_METHODS, default=STABILISER_METHODS
    )
    parser.add_argument("--json", action="store_true", help="the rows as JSON, not markdown")
    args = parser.parse_args(argv)
    spec = CampaignSpec(
        swing_ups=(), stabilisers=tuple(args.stabilisers), tip_mass_changes=(0.0, -0.050)
    )
    rows = sensitivity(args.levels, range(args.seeds), spec)
    print(json.dumps(rows, indent=2) if args.json else markdown(rows), end="")


if __name__ == "__main__":  # pragma: no cover
    main()
