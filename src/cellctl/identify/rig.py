"""The rig an identification experiment drives, the runs' CSV folder, and the error that the
experiments and their fits raise.

An experiment drives an `AxisRig`: one sample period `dt`, `reset(q0)` to bring the axis to rest,
`step(u)` to hold the input u for one period and read the encoder. `SimulatedAxis` implements it
over `cellctl.dynamics.AxisPlant`; a driver for a real bench would implement the same three
members (servo to q0 and wait in `reset`, write the DAC and read the encoder in `step`), and
every experiment (`cellctl.identify.experiments`) would then run on the hardware unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

from cellctl.dynamics import AxisPlant
from cellctl.effects import AxisModel
from cellctl.errors import CellctlError
from cellctl.identify.runs import Run, save_run


class ExperimentError(CellctlError, ValueError):
    """An experiment or fit cannot run as asked: the message names the argument or the data."""


class AxisRig(Protocol):
    """One axis an experiment can drive: what a real bench's driver would implement."""

    @property
    def dt(self) -> float:
        """The sample period [s]: each `step` holds the input this long."""
        ...

    def reset(self, q0: float = 0.0) -> float:
        """Bring the axis to rest at q0 [rad] or [m]; return the encoder reading there."""
        ...

    def step(self, u: float) -> float:
        """Hold the input u for one period; return the encoder reading at its end."""
        ...


class SimulatedAxis:
    """An `AxisRig` over AxisPlant: `substeps` plant steps per sample with the input held, and a
    floor-quantized encoder of resolution `quantum` [rad] or [m] (0: unquantized)."""

    def __init__(self, model: AxisModel, dt: float, quantum: float, substeps: int = 5) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ExperimentError(f"SimulatedAxis: dt must be finite and > 0 [s], got {dt}")
        if not (math.isfinite(quantum) and quantum >= 0.0):
            raise ExperimentError(f"SimulatedAxis: quantum must be finite and ≥ 0, got {quantum}")
        if substeps < 1:
            raise ExperimentError(f"SimulatedAxis: substeps must be ≥ 1, got {substeps}")
        check_column_names(model)
        self._dt = float(dt)
        self._quantum = float(quantum)
        self._substeps = int(substeps)
        self._plant = AxisPlant(model, self._dt / self._substeps)

    @property
    def model(self) -> AxisModel:
        """The simulated ("true") axis."""
        return self._plant.model

    @property
    def dt(self) -> float:
        """The sample period [s]."""
        return self._dt

    @property
    def quantum(self) -> float:
        """The encoder resolution [rad] or [m]."""
        return self._quantum

    def reset(self, q0: float = 0.0) -> float:
        """Place the axis at rest at q0, the input history zero; return the reading."""
        return self._measure(self._plant.reset(q0).q)

    def step(self, u: float) -> float:
        """Advance one sample period with u held; return the reading at its end."""
        q = self._plant.state.q
        for _ in range(self._substeps):
            q = self._plant.step(u).q
        return self._measure(q)

    def _measure(self, q: float) -> float:
        if self._quantum == 0.0:
            return q
        return math.floor(q / self._quantum) * self._quantum


def _column_name_problem(name: str) -> str | None:
    """Why `name` cannot head a CSV column that `load_run` reads back, or None if it can."""
    if not name.strip():
        return "is empty"
    if name != name.strip():  # the reader strips header cells, so the name would never match
        return "has spaces around it"
    for char in ',"\r\n':  # a separator, a quote or a line break splits or misparses the header
        if char in name:
            return f"holds {char!r}"
    return None


def check_column_names(model: AxisModel) -> None:
    """Refuse a model whose input or coordinate name cannot be a column of the runs' CSV
    (`save_run` writes the names as they are; `model diagnose` would then refuse its runs)."""
    for field in ("input", "coordinate"):
        name = getattr(model, field)
        problem = _column_name_problem(name)
        if problem is not None:
            raise ExperimentError(
                f"model {model.name!r}: field {field!r} = {name!r} {problem}, so the runs' CSV "
                "header could not name that column; use a plain name such as 'u' or 'q'"
            )


def save_runs(
    runs: Sequence[Run], directory: str | Path, model: AxisModel, comment: str = ""
) -> list[Path]:
    """Write each run as DIRECTORY/{run.name}.csv in the contract's form, with the model's
    input and coordinate column names; the directory is created. Returns the paths."""
    check_column_names(model)
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for run in runs:
        path = out / f"{run.name}.csv"
        save_run(run, path, model.input, model.coordinate, comment)
        paths.append(path)
    return paths
