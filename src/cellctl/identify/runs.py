"""Measured runs in the interchange form of shared/plant-model.md: CSV with a header, `#` comments.

Every error names the file and, where there is one, the line and the column.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cellctl.errors import ConfigError
from cellctl.geometry import Array

RATE_TOLERANCE = 1e-3  # [-] relative spread of Δt accepted as "a fixed rate"


@dataclass(frozen=True)
class Run:
    """One experiment of one axis: input and encoder position at a fixed rate."""

    name: str
    t: Array  # (N,) [s]
    u: Array  # (N,) input, the bench's unit
    q: Array  # (N,) [rad] or [m], as measured (quantized)

    @property
    def dt(self) -> float:
        """Sampling period [s]."""
        return float((self.t[-1] - self.t[0]) / (len(self.t) - 1))

    def __len__(self) -> int:
        return len(self.t)

    def slice(self, start: int, stop: int) -> Run:
        return Run(
            f"{self.name}[{start}:{stop}]",
            self.t[start:stop],
            self.u[start:stop],
            self.q[start:stop],
        )


def load_run(path: str | Path, input_column: str, coordinate_column: str) -> Run:
    """Read one run; the model names its input and coordinate columns."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark is not part of the header
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read run: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        line = path.read_bytes()[: exc.start].count(b"\n") + 1
        raise ConfigError(f"{path}:{line}: not UTF-8 text ({exc.reason})") from None
    lines = text.splitlines()
    first = 0
    while first < len(lines) and (lines[first].startswith("#") or not lines[first].strip()):
        first += 1
    if first == len(lines):
        raise ConfigError(f"{path}: no header row (only comments or blank lines)")
    header = [h.strip() for h in next(csv.reader([lines[first]]))]
    repeated = sorted({h for h in header if header.count(h) > 1})
    if repeated:  # which of two columns of one name is meant cannot be told
        raise ConfigError(f"{path}:{first + 1}: the header names {', '.join(repeated)} twice")
    columns = {"t": "t", "input": input_column, "coordinate": coordinate_column}
    index = {}
    for role, name in columns.items():
        if name not in header:
            raise ConfigError(
                f"{path}:{first + 1}: no column {name!r} ({role}); "
                f"the header has {', '.join(header)}"
            )
        index[role] = header.index(name)
    rows: list[list[float]] = []
    row_lines: list[int] = []  # the file line of each row, for messages
    for lineno, row in enumerate(csv.reader(lines[first + 1 :]), start=first + 2):
        if not row or (len(row) == 1 and not row[0].strip()):
            continue
        if len(row) != len(header):
            raise ConfigError(f"{path}:{lineno}: {len(row)} fields, the header has {len(header)}")
        values = []
        for role in ("t", "input", "coordinate"):
            cell = row[index[role]].strip()
            try:
                value = float(cell)
            except ValueError:
                raise ConfigError(
                    f"{path}:{lineno}: column {columns[role]!r}: {cell!r} is not a number"
                ) from None
            if not math.isfinite(value):
                raise ConfigError(
                    f"{path}:{lineno}: column {columns[role]!r}: {cell!r} is not finite"
                )
            values.append(value)
        rows.append(values)
        row_lines.append(lineno)
    if len(rows) < 10:
        raise ConfigError(f"{path}: {len(rows)} samples; a run needs at least 10")
    data = np.array(rows)
    t = data[:, 0]
    steps = np.diff(t)
    if np.any(steps <= 0):
        bad = int(np.argmax(steps <= 0))
        raise ConfigError(
            f"{path}:{row_lines[bad + 1]}: column 't' does not increase ({t[bad]} → {t[bad + 1]})"
        )
    mean = float(np.mean(steps))
    if np.max(np.abs(steps - mean)) > RATE_TOLERANCE * mean:
        bad = int(np.argmax(np.abs(steps - mean)))
        raise ConfigError(
            f"{path}:{row_lines[bad + 1]}: not a fixed rate: Δt = {steps[bad]:.6g} s where the "
            f"mean is {mean:.6g} s (tolerance {RATE_TOLERANCE:.0e} relative)"
        )
    return Run(path.stem, t, data[:, 1], data[:, 2])


def save_run(
    run: Run, path: str | Path, input_column: str, coordinate_column: str, comment: str = ""
) -> None:
    """Write a run in the interchange form."""
    lines = [f"# {line}" for line in comment.splitlines()] + [
        f"t,{input_column},{coordinate_column}"
    ]
    lines += [f"{t:.9g},{u:.12g},{q:.12g}" for t, u, q in zip(run.t, run.u, run.q, strict=True)]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
