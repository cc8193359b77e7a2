"""The inverted-pendulum rig as a cell device (issue 8): runs the thesis's campaign — each
swing-up from hanging rest, each stabiliser held, the lighter tip masses — and reports it.

Simulated (``driver = ""``): the rig and its firmware in-process (`cellctl.control.
pendulum_campaign`), paced at `time_scale` sim seconds per wall second; 0 runs as fast as the CPU
allows, each update stepping the sim for about 70 % of the period's wall time, which is also what
an update may spend at any `time_scale` (a faster one than the CPU keeps up with falls behind, and
a stop is still seen within a period). With
``driver = "pendulum_arduino"`` and a `port`, the same trials run on a real rig (or its emulator)
through its serial protocol, at the rig's own pace (`time_scale` does not apply: the device
takes every log line each period); the tip mass is whatever is mounted, so only the nominal case
runs. The port is closed once the summary is out.

Streams (keys ``cellctl/<cell>/<name>/<stream>``, stamps on the cell clock):
- ``rig_state`` (RigState) at `publish_hz` wall: the quantities of `RIG_STATE_NAMES`
  (cellctl.control.pendulum_campaign, each with its unit), SI units;
- ``outcome`` (RigEvent): one event per trial ("swing_up", "stabilise"; detail its result), and
  last "summary", whose detail is the report section; then the device finishes and exits 0.
Listens to ``estop`` (any device) and ``command`` "stop": control off, current 0, then finish.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from cellctl.bus.keys import key
from cellctl.bus.messages import Command, EStop, RigEvent, RigState
from cellctl.bus.session import Bus, Publisher
from cellctl.control.pendulum_campaign import (
    RIG_STATE_NAMES,
    STABILISER_METHODS,
    SWING_UP_METHODS,
    Campaign,
    CampaignSpec,
)
from cellctl.devices.config import known_fields
from cellctl.devices.drivers import load_driver
from cellctl.devices.streams import COMMAND, ESTOP, OUTCOME, RIG_STATE
from cellctl.dynamics.cart_pole import CartPoleParams
from cellctl.dynamics.cart_pole_disturbance import CartPoleDisturbance
from cellctl.errors import ConfigError

NAMES = ",".join(RIG_STATE_NAMES)  # rig_state's names; their units in RIG_STATE_NAMES
DRIVERS = ("", "pendulum_arduino")
BUSY_SHARE = 0.7  # of a period's wall time an update may spend simulating (all of it at 0)
PERIOD = 0.02  # [s] wall
CURRENT = RIG_STATE_NAMES.index("current")
CONTROLLER = RIG_STATE_NAMES.index("controller_index")


@dataclass(frozen=True, kw_only=True)
class PendulumDeviceConfig:
    name: str = "pendulum"
    time_scale: float = 1.0  # sim s per wall s; 0: as fast as the CPU allows; not with a driver
    swing_ups: tuple[str, ...] = SWING_UP_METHODS
    stabilisers: tuple[str, ...] = STABILISER_METHODS
    hold_s: float = 30.0  # [s] each stabiliser is held after its catch
    tip_mass_changes: tuple[float, ...] = (0.0, -0.026, -0.050)  # [kg] the cases
    swing_up_timeout: float = 20.0  # [s]
    driver: str = ""  # "": simulated; "pendulum_arduino": the rig's serial protocol on `port`
    port: str = ""
    publish_hz: float = 50.0  # [Hz] wall, of rig_state
    # the simulated rig's random cart force and pendulum torque (cellctl.dynamics.
    # cart_pole_disturbance); off by default, refused with a driver (a real rig brings its own)
    disturbance: CartPoleDisturbance = field(default_factory=CartPoleDisturbance)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> PendulumDeviceConfig:
        known_fields(cls, data, where)
        values = dict(data)
        for name in ("swing_ups", "stabilisers", "tip_mass_changes"):
            if name in values:
                v = values[name]
                if isinstance(v, str) or not isinstance(v, list | tuple):
                    raise ConfigError(f"{where}.{name}: {v!r} is not a list")
                values[name] = tuple(v)
        # Whether a method list may be empty is CampaignSpec's rule (one may, not both), met
        # through campaign_spec() below. An empty tip_mass_changes is refused here: with a
        # driver the campaign is given the nominal case whatever the list says, and would not.
        if "tip_mass_changes" in values and not values["tip_mass_changes"]:
            raise ConfigError(f"{where}.tip_mass_changes: is empty; give at least one")
        if "disturbance" in values:
            values["disturbance"] = CartPoleDisturbance.from_mapping(
                values["disturbance"], f"{where}.disturbance"
            )
        try:
            config = cls(**values)
            config.campaign_spec()
        except ConfigError as error:
            raise ConfigError(f"{where}: {error}") from None
        except TypeError as error:
            raise ConfigError(f"{where}: {error}") from None
        if not (math.isfinite(config.time_scale) and config.time_scale >= 0.0):
            raise ConfigError(f"{where}.time_scale: must be ≥ 0, got {config.time_scale!r}")
        if not config.publish_hz > 0.0:
            raise ConfigError(f"{where}.publish_hz: must be > 0 [Hz], got {config.publish_hz!r}")
        if config.driver not in DRIVERS:
            raise ConfigError(
                f"{where}.driver: {config.driver!r} unknown; choose from '', pendulum_arduino"
            )
        if config.driver and not config.port:
            raise ConfigError(f"{where}.port: the {config.driver} driver needs a serial port")
        if config.driver and config.disturbance.active:
            raise ConfigError(
                f"{where}.disturbance: the simulated rig's only; the {config.driver} driver "
                "runs a real rig (or its emulator, which takes its own)"
            )
        if not config.driver:
            _check_tip_masses(config.tip_mass_changes, f"{where}.tip_mass_changes")
        return config

    def campaign_spec(self) -> CampaignSpec:
        """The campaign's trials; with a driver the nominal case only (the tip mass is
        whatever is mounted), so the report expects no case the rig cannot run."""
        for c in self.tip_mass_changes:
            if isinstance(c, bool) or not isinstance(c, int | float):
                raise ConfigError(f"tip_mass_changes: {c!r} is not a number [kg]")
        changes = (0.0,) if self.driver else tuple(float(c) for c in self.tip_mass_changes)
        return CampaignSpec(
            swing_ups=tuple(self.swing_ups),
            stabilisers=tuple(self.stabilisers),
            hold_s=float(self.hold_s),
            tip_mass_changes=changes,
            swing_up_timeout=float(self.swing_up_timeout),
        )


def _check_tip_masses(changes: tuple[float, ...], where: str) -> None:
    """Each case's tip mass on the simulated rig stays > 0: refused here, naming the key,
    rather than by the model in the middle of the campaign, when that case's trials begin."""
    params = CartPoleParams()
    for change in changes:
        try:
            params.with_tip_mass_change(change)
        except ConfigError:
            raise ConfigError(
                f"{where}: {change:g} kg leaves a tip mass of {params.tip_mass + change:.4g} kg; "
                f"it must stay > 0 (the rig's is {params.tip_mass:g} kg)"
            ) from None


class PendulumDevice:
    def __init__(self, config: PendulumDeviceConfig) -> None:
        self.config = config
        self.name = config.name
        self.period = PERIOD
        self.campaign = self._make_campaign()
        self._state_pub: Publisher[RigState] | None = None
        self._outcome_pub: Publisher[RigEvent] | None = None
        self._stop = threading.Event()  # set from zenoh's threads
        self._stop_reason = ""
        self._events: list[tuple[str, dict[str, Any]]] = []
        self._t0 = 0.0
        self._next_publish = 0.0
        self._finished = False
        self._stopped = False

    def _make_campaign(self) -> Campaign:
        spec = self.config.campaign_spec()
        if self.config.driver:
            # the driver's SerialCampaign has Campaign's interface, over the rig's serial port
            driver = load_driver(self.config.driver)
            campaign: Campaign = driver.SerialCampaign(
                spec, self.config.port, on_trial=self._on_trial
            )
            return campaign
        return Campaign(spec, on_trial=self._on_trial, disturbance=self.config.disturbance)

    # -- bus side ------------------------------------------------------------------------------

    def attach(self, bus: Bus, cell: str, now: float) -> None:
        self._state_pub = bus.publisher(key(cell, self.name, RIG_STATE), RigState)
        self._outcome_pub = bus.publisher(key(cell, self.name, OUTCOME), RigEvent)
        bus.subscribe(f"cellctl/{cell}/*/{ESTOP}", EStop, self._on_estop)
        bus.subscribe(f"cellctl/{cell}/*/{COMMAND}", Command, self._on_command)
        self._t0 = now
        self._next_publish = now

    def _on_estop(self, message: EStop) -> None:
        self._stop_reason = f"estop: {message.reason}"
        self._stop.set()

    def _on_command(self, message: Command) -> None:
        if message.action == "stop":
            self._stop_reason = f"stop command from {message.source or 'someone'}"
            self._stop.set()

    def _on_trial(self, result: dict[str, Any]) -> None:
        self._events.append((str(result["event"]), result))

    # -- the loop ------------------------------------------------------------------------------

    def update(self, now: float) -> None:
        if self._finished:
            return
        if self._stop.is_set():
            self._halt(now)
            return
        self._advance(now)
        self._flush_events(now)
        if now >= self._next_publish:
            self._publish_state(now)
            self._next_publish = max(self._next_publish + 1.0 / self.config.publish_hz, now)
        if self.campaign.done:
            self._emit(now, "summary", self.campaign.summary())
            self.campaign.halt()  # control off and, with a driver, its port closed
            self._publish_state(now, control_off=True)
            self._stopped = self._finished = True

    def _advance(self, now: float) -> None:
        """Step the campaign for at most BUSY_SHARE of a period's wall time, so a stop or an
        e-stop is seen within a period: a `time_scale` faster than the CPU can simulate (one
        loop period costs about 0.4 ms) lets the sim fall behind, never the bus work. Paced,
        it stops early once the sim has reached `time_scale` × the wall time since the start.
        With a driver the rig's own loop sets the pace: take everything it has sent each
        period (a host that reads only when a sim clock says so lets the port overflow)."""
        campaign = self.campaign
        paced = self.config.time_scale > 0.0 and not self.config.driver
        target = (now - self._t0) * self.config.time_scale  # [s] of sim wanted by now
        budget = time.monotonic() + BUSY_SHARE * self.period
        while not campaign.done and time.monotonic() < budget:
            if paced and self._sim_time() >= target:
                return
            campaign.step()

    def _sim_time(self) -> float:
        return float(self.campaign.sim_time)

    def _flush_events(self, now: float) -> None:
        while self._events:
            event, detail = self._events.pop(0)
            self._emit(now, event, detail)

    def _emit(self, now: float, event: str, detail: dict[str, Any]) -> None:
        assert self._outcome_pub is not None
        self._outcome_pub.put(RigEvent(stamp=now, event=event, detail=json.dumps(detail)))

    def _publish_state(self, now: float, *, control_off: bool = False) -> None:
        """The newest loop period's state; `control_off` once the campaign is halted, so the
        last state a viewer shows is the control off at 0 A, not the controller that ran."""
        values = self.campaign.latest_values()
        if values is None or self._state_pub is None:
            return
        if control_off:
            off = list(values)
            off[CURRENT] = off[CONTROLLER] = 0.0
            values = tuple(off)
        self._state_pub.put(RigState(stamp=now, names=NAMES, values=values))

    def _halt(self, now: float) -> None:
        """Control off and the current to zero, report why, then finish."""
        if not self._stopped:
            self._stopped = True
            self.campaign.halt()
            self._flush_events(now)
            summary = self.campaign.summary()
            summary["stopped"] = self._stop_reason
            self._emit(now, "summary", summary)
            self._publish_state(now, control_off=True)
        self._finished = True

    def finished(self) -> bool:
        return self._finished

    def shutdown(self, now: float) -> bool:
        if not self._stopped:
            self._stopped = True
            self.campaign.halt()
            self._publish_state(now, control_off=True)
        return True
