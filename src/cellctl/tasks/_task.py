"""`Task`: a drawing task in the palette frame P, parsed and validated, in SI units."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cellctl.geometry import Array
from cellctl.tasks._curves import Curve, sample_curve

if TYPE_CHECKING:
    from cellctl.tasks._timing import TimedPath


@dataclass(frozen=True)
class Stroke:
    """One pen-down stroke: a chain of curves in P's xy plane, drawn without lifting the pen."""

    name: str  # from the file, or "<type>#<index>"; SVG subpaths are "<file><element path>"
    kind: str  # the primitive it came from: line, polyline, arc, circle, ellipse or svg
    curves: tuple[Curve, ...]  # [m], each starting where the previous ends
    joined: bool = False  # continues the previous stroke's pen-down motion (`continue = true`)

    @property
    def start(self) -> Array:
        """(2,) [m] where the pen touches down."""
        p: Array = self.curves[0].point(np.zeros(1))[0]
        return p

    @property
    def end(self) -> Array:
        """(2,) [m] where the pen lifts."""
        p: Array = self.curves[-1].point(np.ones(1))[0]
        return p

    def points(self, tolerance: float = 5e-5) -> Array:
        """(n, 2) [m] points along the stroke, chords within `tolerance` [m] of the curves."""
        parts = [sample_curve(c, tolerance).p for c in self.curves]
        return np.concatenate([parts[0]] + [p[1:] for p in parts[1:]])


@dataclass(frozen=True)
class Task:
    """A drawing task: pen heights, speeds, limits and strokes, all in SI units in frame P."""

    name: str
    strokes: tuple[Stroke, ...]
    pen_down: float = 0.0  # [m] z of the tip in P while drawing
    pen_up: float = 0.010  # [m] z of the tip in P while travelling between strokes
    draw_speed: float = 0.050  # [m/s] along a stroke
    travel_speed: float = 0.100  # [m/s] pen-up moves between strokes
    approach_speed: float = 0.020  # [m/s] the vertical move down onto a stroke's start
    retract_speed: float = 0.040  # [m/s] the vertical move up from a stroke's end
    acceleration: float = 1.0  # [m/s²] Cartesian limit on |a| of the tip in P
    jerk: float = 20.0  # [m/s³] limit on the jerk along the path (full acceleration in 50 ms)
    tolerance: float = 5e-5  # [m] chord tolerance of curve sampling and corner blends
    corner_angle: float = math.radians(15.0)  # [rad] turns sharper than this stop the pen
    source: Path | None = None  # the task file, for messages
    description: str = ""

    def timed(self, *, dt: float = 1e-3) -> TimedPath:
        """The task as a smooth, jerk-limited trajectory in P, tabulated every `dt` [s]."""
        from cellctl.tasks._timing import time_task

        return time_task(self, dt=dt)
