"""The runs made ready for the discrepancy workflow (diagnose.py): velocity and acceleration from
the quantized positions (Savitzky–Golay, derivatives.md), the fit/select/test blocks each sample
belongs to, the samples at rest, blurred or too near an end for the derivatives, and the
multiple-shooting windows of each role; the options that set them, and the refusal of runs too
short for them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.signal import savgol_filter

from cellctl.effects import AxisModel
from cellctl.errors import ConfigError
from cellctl.geometry import Array
from cellctl.identify.candidates import FitData
from cellctl.identify.derivatives import savgol
from cellctl.identify.runs import Run
from cellctl.identify.shooting import Windows, delayed

Mask = NDArray[np.bool_]

MAX_MOVES = 4  # rounds of moves the diagnosis makes at most (DiagnoseOptions.max_moves)


class RunsTooShortError(ConfigError):
    """The runs hold too little for the diagnosis's blocks or windows.

    `problem` says what is missing and `shorter` which DiagnoseOptions fields, made shorter,
    would help; the message advises them by those names. A command words its own remedy with
    `with_remedy`, since only it knows its options (`model diagnose` has --block and --window,
    `bench diagnose` only --seconds).
    """

    def __init__(self, problem: str, shorter: tuple[str, ...]) -> None:
        self.problem = problem
        self.shorter = shorter
        super().__init__(f"{problem} (longer runs, or a shorter {' or '.join(shorter)})")

    def with_remedy(self, remedy: str) -> ConfigError:
        """The same problem with the caller's remedy in place of the options' names."""
        return ConfigError(f"{self.problem} ({remedy})")


@dataclass(frozen=True)
class DiagnoseOptions:
    window_s: float = 0.2  # [s] multiple-shooting window
    block_s: float = 1.0  # [s] fit/select/test blocks
    savgol_s: float = 0.031  # [s] Savitzky–Golay window for v and a
    savgol_order: int = 3
    max_moves: int = MAX_MOVES
    progress: bool = False

    def __post_init__(self) -> None:
        for name, flag in (
            ("window_s", " (--window)"),
            ("block_s", " (--block)"),
            ("savgol_s", ""),
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(
                    f"diagnosis option {name}{flag}: must be finite and > 0, got {value}"
                )


@dataclass
class Prepared:
    """Per-run arrays and the fit/select/test split."""

    runs: list[Run]
    q_smooth: list[Array]
    v: list[Array]
    a: list[Array]
    role: list[NDArray[np.int_]]  # per sample: 0 fit, 1 select, 2 test
    stuck: list[Mask]  # per sample: no encoder change across the derivative window
    blurred: list[Mask]  # per sample: the derivative window spans a rest or a reversal
    edge: list[Mask]  # per sample: too near a run's ends for the derivative window
    dt: float
    window: int  # samples per shooting window
    _window_cache: dict[tuple[int, float], Windows] = field(default_factory=dict)

    def windows(self, role: int, delay: float) -> Windows:
        key = (role, delay)
        if key not in self._window_cache:
            self._window_cache[key] = self._make_windows(role, delay)
        return self._window_cache[key]

    def _make_windows(self, role: int, delay: float) -> Windows:
        q0, v0, us, qs = [], [], [], []
        w = self.window
        for run, qsm, v, r, edge in zip(
            self.runs, self.q_smooth, self.v, self.role, self.edge, strict=True
        ):
            u = delayed(run.t - run.t[0], run.u, delay)
            for start in range(0, len(run) - w - 1, w):
                if r[start] != role or r[start + w] != role or edge[start] or edge[start + w]:
                    continue
                q0.append(qsm[start])
                v0.append(v[start])
                us.append(u[start : start + w])
                qs.append(run.q[start : start + w + 1])
        if not q0:
            names = ", ".join(r.name for r in self.runs)
            raise RunsTooShortError(
                f"runs {names}: no complete {self.window}-sample shooting window fits in a "
                f"{('fit', 'select', 'test')[role]} block; the runs are too short for the blocks "
                "(each run needs several blocks of each role)",
                shorter=("block_s", "window_s"),
            )
        return Windows(np.array(q0), np.array(v0), np.array(us), np.array(qs), self.dt)

    def fit_data(self, model: AxisModel, mask_role: int = 0) -> tuple[FitData, FitData]:
        """(moving samples of the given role, stuck samples of that role)."""

        def gather(pick: list[Mask]) -> FitData:
            runs = list(zip(self.runs, self.q_smooth, self.v, self.a, pick, strict=True))

            def cat(values: list[Array]) -> Array:
                return np.concatenate(values)

            return FitData(
                q=cat([qs[m] for _, qs, _, _, m in runs]),
                v=cat([v[m] for _, _, v, _, m in runs]),
                a=cat([a[m] for _, _, _, a, m in runs]),
                u=cat([r.u[m] for r, _, _, _, m in runs]),
                t=cat([(r.t - r.t[0])[m] for r, _, _, _, m in runs]),
                run=cat([np.full(int(m.sum()), i) for i, (_, _, _, _, m) in enumerate(runs)]),
                dt=self.dt,
                gain=model.gain,
            )

        moving = [
            (r == mask_role) & ~b & ~e
            for r, b, e in zip(self.role, self.blurred, self.edge, strict=True)
        ]
        resting = [
            (r == mask_role) & s & ~e
            for r, s, e in zip(self.role, self.stuck, self.edge, strict=True)
        ]
        return gather(moving), gather(resting)


def prepare(runs: Sequence[Run], options: DiagnoseOptions) -> Prepared:
    dt = runs[0].dt
    for run in runs:
        if abs(run.dt - dt) > 1e-3 * dt:
            raise ConfigError(
                f"run {run.name} is sampled at {1 / run.dt:.6g} Hz, the first at {1 / dt:.6g} Hz: "
                "diagnose runs of one rate together"
            )
    n_sg = max(round(options.savgol_s / dt) | 1, options.savgol_order + 2 | 1)
    window = round(options.window_s / dt)
    if window < 2:
        raise ConfigError(
            f"the shooting window ({options.window_s:g} s) is {window} sample(s) of "
            f"{dt:g} s: it needs at least 2 (is t in seconds?)"
        )
    for run in runs:
        if len(run) < 2 * n_sg:
            raise ConfigError(
                f"run {run.name}: {len(run)} samples; the derivatives' window alone is {n_sg}"
            )
    q_s: list[Array] = []
    vs: list[Array] = []
    as_: list[Array] = []
    roles: list[NDArray[np.int_]] = []
    stucks: list[Mask] = []
    blurs: list[Mask] = []
    edges: list[Mask] = []
    kernel = np.ones(n_sg)
    for run in runs:
        q_s.append(savgol_filter(run.q, n_sg, options.savgol_order, mode="interp"))
        # v and a by the documented method (derivatives.md): one Savitzky–Golay fit per sample.
        derived = savgol(run.q, dt, window_s=options.savgol_s, order=options.savgol_order)
        vs.append(np.asarray(derived.v))
        as_.append(np.asarray(derived.a))
        # Blocks take the roles fit, fit, select, test in a shuffled (seeded) order, so that a
        # periodic excitation cannot put all of one kind of motion in one role.
        block = np.floor((run.t - run.t[0]) / options.block_s).astype(int)
        pattern = np.tile([0, 0, 1, 2], block[-1] // 4 + 1)
        roles.append(np.random.default_rng(len(roles)).permutation(pattern)[block])
        change = np.abs(np.diff(run.q, prepend=run.q[0])) > 0
        moving = np.convolve(change.astype(float), kernel, mode="same") > 0
        stucks.append(~moving)
        # Within a window of a rest or a reversal the smoothed v and a blur what sgn(v) does
        # sharply; those samples would bias every friction fit, so the regression skips them.
        reversal = np.diff(np.sign(vs[-1]), prepend=np.sign(vs[-1][0])) != 0
        blurs.append(np.convolve((~moving | reversal).astype(float), kernel, mode="same") > 0)
        edge = np.zeros(len(run), dtype=bool)
        edge[: n_sg // 2 + 1] = edge[-(n_sg // 2 + 1) :] = True
        edges.append(edge)
    return Prepared(
        list(runs),
        q_s,
        vs,
        as_,
        roles,
        stucks,
        blurs,
        edges,
        dt,
        window,
    )
