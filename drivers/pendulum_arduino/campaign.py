"""The campaign of `cellctl.control.pendulum_campaign` on a real rig through the driver, with
the same interface (`step`, `done`, `sim_time`, `trial_index`, `halt`, `latest_values`,
`summary`), so the pendulum device runs either. The tip mass is whatever is mounted: only the
nominal case runs. Before each trial the rig is put back at the thesis's start (`r`; on the
real rig the operator returns the cart to the left stop and lets the pendulum hang).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from cellctl.control.pendulum_campaign import (
    STABILISER_METHODS,
    SWING_UP_METHODS,
    CampaignSpec,
    summarize,
)
from cellctl.control.pendulum_common import wrap_angle
from cellctl.dynamics.cart_pole import CartPoleParams

from .driver import PendulumArduinoDriver
from .protocol import LogRecord

_CONTACT_MARGIN = 0.001  # [m] a reading this close to a stop counts as touching it


class SerialCampaign:
    def __init__(
        self,
        spec: CampaignSpec,
        port: str,
        on_trial: Callable[[dict[str, Any]], None] | None = None,
        *,
        params: CartPoleParams | None = None,
    ) -> None:
        self.spec = spec
        self.params = params or CartPoleParams()
        self.on_trial = on_trial
        self.driver = PendulumArduinoDriver(port)
        self._plan = [("swing_up", s, "lqg") for s in spec.swing_ups] + [
            ("stabilise", spec.stabiliser_swing_up, s) for s in spec.stabilisers
        ]
        self.results: list[dict[str, Any]] = []
        self._next = 0
        self._trial: dict[str, Any] | None = None
        self._latest: LogRecord | None = None
        self._halted = False
        self.sim_time = 0.0  # [s] of rig time over the trials so far

    @property
    def done(self) -> bool:
        return self._halted or (self._trial is None and self._next >= len(self._plan))

    @property
    def trial_index(self) -> int:
        return self._next - (0 if self._trial is None else 1)

    def _start(self) -> None:
        kind, swing_up, stabiliser = self._plan[self._next]
        self._next += 1
        d = self.driver
        d.enable(False)
        d.select(swing_up=swing_up, stabiliser=stabiliser)
        d.reset()
        d.set_logging(True)
        d.records()  # drop what came before the reset
        d.enable(True)
        self._trial = {"kind": kind, "swing_up": swing_up, "stabiliser": stabiliser,
                       "t0": None, "t_catch": None, "t_drop": None, "contact": False,
                       "window": [], "t": 0.0}  # fmt: skip

    def step(self) -> LogRecord | None:
        """Handle the records of up to one loop period; None when done."""
        if self.done:
            return None
        if self._trial is None:
            self._start()
        last = None
        for r in self.driver.records(timeout=0.005):
            last = r
            self._take(r)
            if self._trial is None:
                break
        return last

    def _take(self, r: LogRecord) -> None:
        tr = self._trial
        assert tr is not None
        if tr["t0"] is None:
            tr["t0"] = r.t
        t = r.t - tr["t0"]
        self.sim_time += max(0.0, t - tr["t"])
        tr["t"] = t
        self._latest = r
        x = r.x - self.params.half_rail  # from the rail's centre
        if abs(x) >= self.params.half_rail - _CONTACT_MARGIN and t > 0.5:
            tr["contact"] = True
        if tr["t_catch"] is None and r.mode == 2:
            tr["t_catch"] = t
        spec, done = self.spec, False
        if tr["kind"] == "swing_up" or tr["t_catch"] is None:
            done = tr["t_catch"] is not None or t >= spec.swing_up_timeout
        elif r.mode != 2:
            tr["t_drop"], done = t, True
        else:
            end = tr["t_catch"] + spec.hold_s
            if t > end - spec.mse_window_s:
                tr["window"].append((x, wrap_angle(r.theta)))
            done = t >= end
        if done:
            self._finish()

    def _finish(self) -> None:
        tr = self._trial
        assert tr is not None
        self._trial = None
        self.driver.enable(False)
        caught = tr["t_catch"]
        base = {"case": "nominal", "tip_mass_kg": self.params.tip_mass,
                "rail_contact": tr["contact"], "sim_time_s": round(tr["t"], 3)}  # fmt: skip
        if tr["kind"] == "swing_up":
            swung = caught is not None
            result = {"event": "swing_up", "swing_up": tr["swing_up"],
                      "swung_up": swung, "time_to_catch_s": caught, **base}  # fmt: skip
        else:
            held_s = 0.0 if caught is None else (tr["t_drop"] or tr["t"]) - caught
            held = caught is not None and tr["t_drop"] is None and held_s >= self.spec.hold_s - 1e-9
            w = tr["window"]

            def mean_sq(k: int) -> float | None:
                return sum(v[k] ** 2 for v in w) / len(w) if held and w else None

            result = {"event": "stabilise", "stabiliser": tr["stabiliser"],
                      "swing_up": tr["swing_up"], "caught": caught is not None,
                      "time_to_catch_s": caught, "held": held, "held_s": held_s,
                      "mse_cart_m": mean_sq(0), "mse_angle_rad": mean_sq(1),
                      "mse_cart_m_true": None, "mse_angle_rad_true": None, **base}  # fmt: skip
        self.results.append(result)
        if self.on_trial is not None:
            self.on_trial(result)

    def halt(self) -> None:
        if not self._halted:
            self._halted = True
            self._trial = None
            self.driver.close()

    def latest_values(self) -> tuple[float, ...] | None:
        r, tr = self._latest, self._trial
        if r is None:
            return None
        h = self.params.half_rail
        kind = self._plan[min(max(0, self.trial_index), len(self._plan) - 1)]  # done: the last
        return (
            self.sim_time, r.x - h, r.theta, r.x_dot_hat, r.theta_dot_hat, r.current,
            float(r.mode), float(SWING_UP_METHODS.index(kind[1])),
            float(STABILISER_METHODS.index(kind[2])), r.x - h, r.theta,
            wrap_angle(r.theta), float(self.trial_index), self.params.tip_mass,
            self.params.rail_length, 1.0 if tr is not None and tr["contact"] else 0.0,
        )  # fmt: skip

    def summary(self) -> dict[str, Any]:
        out = summarize(self.results, self.spec)
        out["driver"] = "pendulum_arduino"
        return out
