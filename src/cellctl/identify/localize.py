"""Where simulation and measurement part: the residual's energy by variable and range.

For each variable (time, position, velocity, acceleration, input) the samples are cut into
quantile bins; the contiguous range of bins whose share of the squared residual most exceeds
its share of the samples is the place the disagreement concentrates. The variables are ranked
by that excess: a missing viscous term piles its residual at high |velocity|; a missing Coulomb
term spreads it evenly over the speeds of each sign (measured: no velocity range holds more than
0.1 beyond its share of samples, against 0.3 for viscous), so it shows as a disagreement by sign,
in the input or in the direction of motion rather than at one speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cellctl.geometry import Array

BINS = 20


@dataclass(frozen=True)
class Disagreement:
    variable: str
    low: float
    high: float
    share: float  # share of the total squared residual in [low, high]
    sample_share: float  # share of the samples in that range

    def to_dict(self) -> dict[str, float | str]:
        return {
            "variable": self.variable,
            "low": self.low,
            "high": self.high,
            "share": self.share,
            "sample_share": self.sample_share,
        }


def _best_range(values: Array, energy: Array) -> Disagreement | None:
    edges = np.unique(np.percentile(values, np.linspace(0, 100, BINS + 1)))
    if len(edges) < 3:
        return None
    which = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, len(edges) - 2)
    e = np.bincount(which, weights=energy, minlength=len(edges) - 1) / max(energy.sum(), 1e-300)
    n = np.bincount(which, minlength=len(edges) - 1) / len(values)
    excess = e - n
    # Maximum-sum contiguous run of bins (Kadane).
    best, best_lo, best_hi, run, run_lo = -np.inf, 0, 0, 0.0, 0
    for i, x in enumerate(excess):
        if run <= 0.0:
            run, run_lo = x, i
        else:
            run += x
        if run > best:
            best, best_lo, best_hi = run, run_lo, i
    sl = slice(best_lo, best_hi + 1)
    return Disagreement(
        "", float(edges[best_lo]), float(edges[best_hi + 1]), float(e[sl].sum()), float(n[sl].sum())
    )


def locate(residual: Array, variables: dict[str, Array], top: int = 3) -> list[Disagreement]:
    """The `top` variables where the squared residual concentrates most, best first; none
    when the residual is not finite everywhere (a model whose terms overflow): shares of an
    infinite total say nothing."""
    if not np.all(np.isfinite(residual)):
        return []
    scale = float(np.max(np.abs(residual))) if residual.size else 0.0
    energy = (residual / scale) ** 2 if scale > 0.0 else residual**2  # shares only: no overflow
    found = []
    for name, values in variables.items():
        d = _best_range(values, energy)
        if d is not None:
            found.append(Disagreement(name, d.low, d.high, d.share, d.sample_share))
    found.sort(key=lambda d: d.share - d.sample_share, reverse=True)
    return found[:top]
