"""A short identification experiment on a rig and the discrepancy workflow on it.

The experiment is open loop: the torque command ramps from 0 to ±peak and back, once each way
(`seconds` per ramp). The axis sticks until the command passes the breakaway, slips, and then
follows the kinetic friction curve down as the command falls, so one ramp shows the breakaway,
the Stribeck dip and the viscous rise. The runs go through the rig's amplifier and encoder
(`BenchAxis`), and the workflow (`cellctl.identify.diagnose`, what `cellctl model diagnose`
runs) starts from the rig's `given` model, which knows the inertia but not the friction.

Closed-loop PD runs were tried first and identified poorly on the DC-motor bench: with 1.5 N·m
of friction on 0.0011 kg·m² the PD axis sticks most of the time (69 % of samples on a swept
reference) and never slides steadily, so the workflow explained the data with a large viscous
term instead of the Stribeck curve.
"""

from __future__ import annotations

import time
from typing import Any, NamedTuple

import numpy as np

from cellctl.dynamics.dc_motor import BenchAxis
from cellctl.effects import AxisModel
from cellctl.identify.diagnose import DiagnoseOptions, Diagnosis, diagnose
from cellctl.identify.runs import Run
from cellctl.study.rigs import Rig

RAMP_PEAK = 1.6  # [-] × the rig's breakaway
RAMP_SECONDS = 2.0  # [s] per ramp, up and down
OPTIONS = DiagnoseOptions(window_s=0.05, block_s=0.25)  # the runs are 2 s: short blocks


class Identification(NamedTuple):
    runs: list[Run]
    diagnosis: Diagnosis
    model: AxisModel  # the corrected model (what --out writes)
    seconds: float  # [s] the workflow's wall time

    def report(self) -> dict[str, Any]:
        rep = self.diagnosis.report()
        return {
            "experiment": (
                f"open-loop torque ramps 0 → ±{RAMP_PEAK:g} × breakaway → 0, "
                f"{RAMP_SECONDS:g} s each, through the amplifier and encoder"
            ),
            "samples": sum(len(r) for r in self.runs),
            "given": self.diagnosis.given.to_dict(),
            "named": rep["named"],
            "dropped": rep["dropped"],
            "gap_before": rep["gap_before"],
            "gap_after": rep["gap_after"],
            "metric": rep["metric"],
            "model": self.model.to_dict(),
            "seconds": self.seconds,
        }


def ramp_runs(rig: Rig, *, peak: float = RAMP_PEAK, seconds: float = RAMP_SECONDS) -> list[Run]:
    """The two ramps (+, −) as measured runs: commanded torque u, encoder position q."""
    axis = BenchAxis(rig.truth, rig.amplifier, rig.encoder, dt=rig.dt, substeps=5)
    n = round(seconds / rig.dt)
    t = np.arange(n, dtype=np.float64) * rig.dt
    shape = 1.0 - np.abs(2.0 * t / seconds - 1.0)
    runs = []
    for name, sign in (("ramp_pos", 1.0), ("ramp_neg", -1.0)):
        u = sign * peak * rig.breakaway * shape
        q = np.empty(n)
        q[0] = axis.reset(rig.q0)
        for k in range(n - 1):
            q[k + 1] = axis.step(float(u[k]))
        runs.append(Run(name, t, u, q))
    return runs


def identify(rig: Rig, runs: list[Run] | None = None) -> Identification:
    """The discrepancy workflow on the rig's ramps (or on `runs`), from `rig.given`."""
    runs = ramp_runs(rig) if runs is None else runs
    start = time.perf_counter()
    diagnosis = diagnose(rig.given, runs, OPTIONS)
    return Identification(runs, diagnosis, diagnosis.corrected, time.perf_counter() - start)
