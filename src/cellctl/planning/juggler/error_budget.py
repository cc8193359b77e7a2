"""The release-angle error budget of §4.7 and Appendix I, reproduced — and corrected.

The report asked how far the release angle may be off before the ball misses the hoop's
±0.0508 m, for v0 = 3.834 m/s (√(2·9.8·0.75)) from an arm of 0.6985 m. Its projmotionerror.m
releases the ball at angle error ε (launch angle π/2 − ε, from y0 = −l·sin ε) and takes the
landing time as t = (v_y − v0y)/(−g) with v_y = +√(v0y² − 2·g·(0 − y0)): the *positive* root, the
moment the ball passes y = 0 on its way *up*. Swept over ±0.3 rad that gives about ±0.27 rad —
the "about 16 %" (15.8°) of the report. With the root of the ball coming back *down* (v_y < 0)
the tolerance is about ±0.017 rad (1°): sixteen times tighter, which is what the report's tests
found ("far less room for error than these calculations suggested").
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cellctl.geometry import Array

REPORT_SPEED = 3.834  # [m/s] Fig. 26
REPORT_ARM = 0.6985  # [m] projmotionerror.m
REPORT_G = 9.8  # [m/s²] projmotionerror.m
HOOP = 0.0508  # [m] §4.7: half the catching diameter


def landing_offset(error: Array, speed: float, arm: float, g: float, *, descending: bool) -> Array:
    """Horizontal landing offset [m] at the release height for release-angle errors [rad]
    (Appendix I's geometry; `descending=False` is the report's root)."""
    e = np.asarray(error, dtype=float)
    launch = math.pi / 2 - e
    y0 = -arm * np.sin(e)
    v0x, v0y = np.cos(launch) * speed, np.sin(launch) * speed
    vy = np.sqrt(np.maximum(v0y**2 - 2.0 * g * (0.0 - y0), 0.0)) * (-1.0 if descending else 1.0)
    t = (vy - v0y) / (-g)
    return np.asarray(v0x * t * np.sign(e))


class Tolerance(NamedTuple):
    low: float  # [rad] most negative release-angle error still within the hoop
    high: float  # [rad] most positive

    @property
    def degrees(self) -> tuple[float, float]:
        return math.degrees(self.low), math.degrees(self.high)


def tolerance(
    speed: float = REPORT_SPEED,
    arm: float = REPORT_ARM,
    g: float = REPORT_G,
    *,
    descending: bool,
    hoop: float = HOOP,
    span: float = 0.3,
) -> Tolerance:
    """The release-angle interval around 0 [rad] whose landing stays within ±hoop [m]."""
    e = np.linspace(-span, span, 60_001)
    inside = np.abs(landing_offset(e, speed, arm, g, descending=descending)) <= hoop
    i0 = len(e) // 2
    lo = hi = i0
    while hi + 1 < len(e) and inside[hi + 1]:
        hi += 1
    while lo - 1 >= 0 and inside[lo - 1]:
        lo -= 1
    return Tolerance(float(e[lo]), float(e[hi]))


def budget() -> dict[str, object]:
    """The report's numbers and the corrected ones, for the campaign's report section."""
    as_written = tolerance(descending=False)
    faster = tolerance(REPORT_SPEED * 1.1, descending=False)
    corrected = tolerance(descending=True)
    corrected_faster = tolerance(REPORT_SPEED * 1.1, descending=True)
    return {
        "speed_m_s": REPORT_SPEED,
        "arm_m": REPORT_ARM,
        "hoop_m": HOOP,
        "report_script_rad": [as_written.low, as_written.high],
        "report_script_deg": list(as_written.degrees),
        "report_script_at_110pct_speed_deg": list(faster.degrees),
        "descending_root_rad": [corrected.low, corrected.high],
        "descending_root_deg": list(corrected.degrees),
        "descending_root_at_110pct_speed_deg": list(corrected_faster.degrees),
        "note": (
            "Appendix I takes the ball's rising pass through the release height as its landing; "
            "the falling pass gives a tolerance about 16 times tighter"
        ),
    }
