"""Refusing a run whose loop ran away: an input that grows without bound is no excitation.

A closed loop with a delay it cannot bear (a PD tuned without it) oscillates with an envelope
that grows exponentially: the review's 8 Hz loop with a 10 ms delay reached 270 000 V in 6 s.
Its last swings outweigh the rest in every fit and gap, and no bench delivers them.

The run is judged by the peaks of |u| over its tenths. It is a runaway when its envelope (the
largest peak so far, so that one dip of a beating loop does not hide the growth)

- ends RUNAWAY times the early level, the median peak of the first half: a tiny pre-load at
  the start (1 mV before a quasi-static ramp to 1 V) is not the baseline, and a ramp, which
  grows in proportion to time, gains only a few times its early level; and
- is still growing at the end, STILL_GROWING times over the last three tenths: exponential
  growth multiplies the envelope in every equal span, while a step to a new level that is then
  held (a breakaway test's pre-load, then its level) has stopped growing.

A loop held at its actuator's limit is bounded, so it is not refused here: the input is then
what a bench delivers, and the limit is the diagnosis's torque_saturation to find.
"""

from __future__ import annotations

import numpy as np

from cellctl.errors import ConfigError
from cellctl.identify.runs import Run

PARTS = 10  # the run is judged by the peaks of its tenths
RUNAWAY = 100.0  # [-] an envelope ending this many times the first half's median peak ...
STILL_GROWING = 2.0  # [-] ... and growing this much over the last three tenths: a runaway
MIN_PARTS = 5  # tenths with input (from the first one on) needed to judge the growth


def refuse_runaway(run: Run) -> None:
    """Refuse a run whose input grows without bound (an unstable loop), naming it and the
    growth; any other run passes."""
    peaks = np.array([np.max(np.abs(part)) for part in np.array_split(run.u, PARTS) if part.size])
    started = np.flatnonzero(peaks > 0.0)
    if started.size == 0:
        return
    peaks = peaks[started[0] :]  # from the first tenth with input: before it, nothing grows
    if peaks.size < MIN_PARTS:
        return
    first_half = peaks[: peaks.size // 2]
    early = float(np.median(first_half)) or float(np.min(first_half[first_half > 0.0]))
    envelope = np.maximum.accumulate(peaks)
    end = float(envelope[-1])
    grown, growing = end / early, end / float(envelope[-4])
    if grown >= RUNAWAY and growing >= STILL_GROWING:
        raise ConfigError(
            f"run {run.name}: its input grows from {early:.3g} (the median peak of the first "
            f"half's tenths) to {end:.3g} (×{grown:.3g}), still ×{growing:.3g} over the last "
            "three tenths: a loop that runs away (unstable), not an excitation; record it with "
            "a loop that holds the axis (lower gains, or the delay in the tuning) and diagnose "
            "that"
        )
