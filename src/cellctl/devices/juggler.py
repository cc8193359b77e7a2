"""The juggler rig as a cell device: the throwing campaign (cellctl.control.juggler.campaign)
stepped in pace with the cell clock, its state and its outcomes on the bus.

Outputs
- `rig_state` (RigState) at `publish_hz` of wall time, the names in RIG_STATE_NAMES: sim time
  `t` [s], `pan`, `tilt` [rad], and positions [m] in the rig frame R — z up, the pan axis
  through its origin at the floor, the tilt axis PIVOT_HEIGHT above it (R is the simulation's
  frame W lowered by PIVOT_HEIGHT): the tilt pivot `pivot_*` (the arm's root, 0.2 m off the pan
  axis), the cradle's centre `cradle_*`, the ball `ball_*`, the predicted landing `landing_*`
  (the controller's expectation), `in_flight` (1 while the ball flies), `throw` (the index of the
  throw under way) and `caught` (catches so far).
- `outcome` (RigEvent): event "throw" per throw (detail: that throw's outcome), then, last,
  event "summary" (detail: the campaign's report section). Then the device finishes.

Inputs: `estop` (EStop, from anyone in the cell) and `command` (Command "stop"): the arm brakes to
rest, the summary (with `stopped_early` and, when the throws were cut short, `stopped`: why) is
published, and the device finishes.

Pacing: `time_scale` simulated seconds per wall second; 0 runs as fast as the CPU allows, each
update stepping the simulation until 70 % of the period's wall time is used.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from cellctl.bus.keys import key
from cellctl.bus.messages import Command, EStop, RigEvent, RigState
from cellctl.bus.session import Bus, Publisher
from cellctl.control.juggler.campaign import PLANNERS, Campaign, CampaignConfig, check_throw
from cellctl.devices.config import known_fields
from cellctl.devices.streams import COMMAND, ESTOP, OUTCOME, RIG_STATE
from cellctl.errors import ConfigError
from cellctl.planning.juggler.release import KINDS, InfeasibleThrowError

PIVOT_HEIGHT = 0.5  # [m] the tilt axis above the rig frame's origin (the floor)
BUSY_SHARE = 0.7  # time_scale 0: share of a period spent stepping
MAX_STEPS_PER_UPDATE = 2000  # a paced update never steps more than this (2 s of simulation)
RIG_STATE_NAMES = (
    "t,pan,tilt,pivot_x,pivot_y,pivot_z,cradle_x,cradle_y,cradle_z,ball_x,ball_y,ball_z,"
    "landing_x,landing_y,landing_z,in_flight,throw,caught"
)


@dataclass(frozen=True, kw_only=True)
class JugglerDeviceConfig:
    name: str = "juggler"
    throws: int = 10
    throw: str = "vertical"  # "vertical" | "forward"
    perturbations: bool = True
    seed: int = 0
    time_scale: float = 1.0  # simulated seconds per wall second; 0: as fast as possible
    publish_hz: float = 50.0  # [Hz] of rig_state, wall time
    period: float = 0.02  # [s] the device's loop period (wall)
    height: float = 1.0  # [m] vertical toss height
    flight_time: float = 1.0  # [s] forward throw's flight
    planner: str = "ruckig"  # "ruckig" | "piecewise"
    ball_sensor: bool = True  # the catch refined from the ball tracker; False: encoders only

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> JugglerDeviceConfig:
        known_fields(cls, data, where)
        for field, kind in (("name", str), ("throw", str), ("planner", str)):
            if field in data and not isinstance(data[field], kind):
                raise ConfigError(f"{where}.{field}: {data[field]!r} is not a string")
        for field in ("perturbations", "ball_sensor"):
            if field in data and not isinstance(data[field], bool):
                raise ConfigError(f"{where}.{field}: {data[field]!r} is not true/false")
        for field in ("throws", "seed"):
            value = data.get(field, 0)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{where}.{field}: {value!r} is not an integer")
        values = dict(data)
        for field in ("time_scale", "publish_hz", "period", "height", "flight_time"):
            if field in values:
                value = values[field]
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise ConfigError(f"{where}.{field}: {value!r} is not a number")
                values[field] = float(value)
        config = cls(**values)
        if config.throw not in KINDS:
            raise ConfigError(f"{where}.throw: {config.throw!r}; valid: {', '.join(KINDS)}")
        if config.planner not in PLANNERS:
            raise ConfigError(f"{where}.planner: {config.planner!r}; valid: {', '.join(PLANNERS)}")
        if config.throws < 1:
            raise ConfigError(f"{where}.throws: must be ≥ 1, got {config.throws}")
        if config.seed < 0:  # numpy's SeedSequence takes none, deep in the campaign's set-up
            raise ConfigError(f"{where}.seed: must be a whole number ≥ 0, got {config.seed}")
        if not (math.isfinite(config.time_scale) and config.time_scale >= 0.0):
            raise ConfigError(f"{where}.time_scale: must be ≥ 0, got {config.time_scale}")
        for field in ("publish_hz", "period", "height", "flight_time"):
            value = getattr(config, field)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"{where}.{field}: must be > 0, got {value}")
        _check_throw_at_load(config, where)
        return config

    def campaign(self) -> CampaignConfig:
        return CampaignConfig(
            throws=self.throws,
            throw=self.throw,
            perturbations=self.perturbations,
            seed=self.seed,
            height=self.height,
            flight_time=self.flight_time,
            planner=self.planner,
            ball_sensor=self.ball_sensor,
        )


def _feasible(campaign: CampaignConfig) -> bool:
    try:
        check_throw(campaign)
    except InfeasibleThrowError:
        return False
    return True


def _check_throw_at_load(config: JugglerDeviceConfig, where: str) -> None:
    """Refuse a throw that must not be tried, naming the keys that set it: the throw's own
    (`height` or `flight_time`) and the planner, whose limits decide it as well; and, when
    another planner would pass it, that one (ruckig refuses a 0.95 s forward flight that the
    piecewise planner throws, and the piecewise a 0.04 m toss that ruckig throws)."""
    campaign = config.campaign()
    try:
        check_throw(campaign)
    except InfeasibleThrowError as error:
        field, unit = ("height", "m") if config.throw == "vertical" else ("flight_time", "s")
        passing = [
            other
            for other in PLANNERS
            if other != config.planner and _feasible(replace(campaign, planner=other))
        ]
        instead = "".join(f"; planner = {other!r} would throw it" for other in passing)
        raise ConfigError(
            f"{where}.{field} = {getattr(config, field):g} {unit} "
            f"(planner = {config.planner!r}): {error}{instead}"
        ) from None


class JugglerDevice:
    def __init__(self, config: JugglerDeviceConfig) -> None:
        self.config = config
        self.name = config.name
        self.period = config.period
        # Planned and checked here: an infeasible throw is refused before the device starts.
        self.campaign = Campaign(config.campaign())
        self._state: Publisher[RigState] | None = None
        self._outcome: Publisher[RigEvent] | None = None
        self._stop = threading.Event()
        self._stop_reason = ""  # why it was stopped, for the summary's `stopped`
        self._t0 = 0.0
        self._sim_t0 = 0.0
        self._next_publish = 0.0
        self._reported = 0
        self._summarized = False

    def attach(self, bus: Bus, cell: str, now: float) -> None:
        self._state = bus.publisher(key(cell, self.name, RIG_STATE), RigState)
        self._outcome = bus.publisher(key(cell, self.name, OUTCOME), RigEvent)
        bus.subscribe(f"cellctl/{cell}/*/{ESTOP}", EStop, self._on_estop)
        bus.subscribe(f"cellctl/{cell}/*/{COMMAND}", Command, self._on_command)
        self._t0 = self._next_publish = now
        self._sim_t0 = self.campaign.rig.t

    def _on_estop(self, message: EStop) -> None:
        self._stop_reason = self._stop_reason or f"estop: {message.reason}"
        self._stop.set()

    def _on_command(self, message: Command) -> None:
        if message.action == "stop":
            self._stop_reason = self._stop_reason or (
                f"stop command from {message.source or 'someone'}"
            )
            self._stop.set()

    # ---- the loop ------------------------------------------------------------------------

    def update(self, now: float) -> None:
        campaign = self.campaign
        if self._stop.is_set():
            campaign.stop()
        if self.config.time_scale > 0.0:
            target = self._sim_t0 + (now - self._t0) * self.config.time_scale
            steps = 0
            while not campaign.finished and campaign.rig.t < target:
                self._step(now)
                steps += 1
                if steps >= MAX_STEPS_PER_UPDATE:
                    break
        else:
            deadline = time.perf_counter() + BUSY_SHARE * self.period
            while not campaign.finished and time.perf_counter() < deadline:
                for _ in range(20):  # check the clock every 20 steps (~20 × 50 µs)
                    self._step(now)
                    if campaign.finished:
                        break
        if now >= self._next_publish:
            self._publish_state(now)
            self._next_publish = now + 1.0 / self.config.publish_hz
        if campaign.finished:
            self._summarize(now)

    def _step(self, now: float) -> None:
        result = self.campaign.step()
        if result is not None:
            self._publish_outcomes(now)

    def finished(self) -> bool:
        return self._summarized

    def shutdown(self, now: float) -> bool:
        """Brake the arm to rest (simulated to the end at once: nothing waits on the wall clock
        for a rig that is being left), report, and go."""
        self.campaign.stop()
        while not self.campaign.finished:
            self._step(now)
        self._publish_state(now)
        self._summarize(now)
        return True

    # ---- publishing ----------------------------------------------------------------------

    def _publish_outcomes(self, now: float) -> None:
        assert self._outcome is not None
        while self._reported < len(self.campaign.results):
            detail = json.dumps(self.campaign.outcome(self._reported))
            self._outcome.put(RigEvent(stamp=now, event="throw", detail=detail))
            self._reported += 1

    def _summarize(self, now: float) -> None:
        if self._summarized:
            return
        assert self._outcome is not None
        self._publish_outcomes(now)
        report = self.campaign.report()
        if report["stopped_early"]:
            report["stopped"] = self._stop_reason or "the process was asked to stop"
        detail = json.dumps(report)
        self._outcome.put(RigEvent(stamp=now, event="summary", detail=detail))
        self._summarized = True

    def state_values(self) -> tuple[float, ...]:
        """The rig_state values, in RIG_STATE_NAMES order."""
        c = self.campaign
        rig = c.rig
        (pan, _), (tilt, _) = rig.pan, rig.tilt
        up = np.array([0.0, 0.0, PIVOT_HEIGHT])
        e = rig.arm.offset
        pivot = np.array([-math.sin(pan) * e, math.cos(pan) * e, 0.0]) + up
        landing = c.controller.predicted_landing if c.controller.plan is not None else rig.cradle.p
        values = (
            rig.t,
            pan,
            tilt,
            *pivot,
            *(rig.cradle.p + up),
            *(rig.ball.p + up),
            *(np.asarray(landing) + up),
            float(rig.in_flight),
            float(len(c.results)),
            float(sum(r.caught for r in c.results)),
        )
        return tuple(float(v) for v in values)

    def _publish_state(self, now: float) -> None:
        assert self._state is not None
        self._state.put(RigState(stamp=now, names=RIG_STATE_NAMES, values=self.state_values()))
