"""A throwing campaign: N throws on the simulated rig, in process, deterministic for a seed.

The throw is planned and checked once (an infeasible one is refused before any motion), then
each throw runs on a rig whose truth differs from what the controller believes. With
`perturbations` on, drawn per throw from the seed's generator:

- friction: every friction level and coefficient of each axis × U(0.9, 1.1) (±10 %);
- inertia: each axis × U(0.95, 1.05) (±5 %);
- release timing: the pouch lets the ball go N(0, (0.5 ms)²) from the moment its push turns
  negative (clipped to ±1.5 ms);
- sensor noise: N(0, (0.5 count)²) on each encoder before its quantization (always quantized);
  with the ball tracker on, its N(0, (3 mm)²) per axis and 5 % of its frames dropped.

Between throws both axes move back to the start pose on a ruckig move (real motion through the
servos, in simulated time). `step()` advances one servo period, so a device can pace it; `run()`
goes to the end. The report section (`report()`) holds `catch_rate`, the landing-error
statistics and every throw's outcome.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any, NamedTuple

import numpy as np

from cellctl.control.juggler.thrower import (
    ControllerSettings,
    ThrowController,
    ThrowResult,
    ThrowRun,
)
from cellctl.dynamics.juggler.encoder import Encoder
from cellctl.dynamics.juggler.parameters import RigParameters, scale_model
from cellctl.dynamics.juggler.rig import JugglerRig, RigModels
from cellctl.errors import ConfigError
from cellctl.planning.juggler import error_budget
from cellctl.planning.juggler.feasibility import Feasibility, check
from cellctl.planning.juggler.piecewise import plan_piecewise
from cellctl.planning.juggler.plan import Reference, ThrowPlan
from cellctl.planning.juggler.release import KINDS, forward_goal, vertical_goal
from cellctl.planning.juggler.retarget import retarget
from cellctl.planning.juggler.smooth import plan_ruckig
from cellctl.sensors.ball_tracker import BallTracker, BallTrackerSpec

PLANNERS = ("ruckig", "piecewise")
START_PAN, START_TILT = 0.0, math.pi / 2  # [rad] the arm horizontal along +x, ball placed
SETTLE = 0.3  # [s] held at the start pose after a return move before the next throw


@dataclass(frozen=True, kw_only=True)
class CampaignConfig:
    throws: int = 20
    throw: str = "vertical"  # "vertical" | "forward"
    perturbations: bool = True
    seed: int = 0
    height: float = 1.0  # [m] vertical toss (Table 1's desired height)
    flight_time: float = 1.0  # [s] forward throw, release to catch
    planner: str = "ruckig"  # "ruckig" | "piecewise"
    friction_spread: float = 0.10  # [1] ± share
    inertia_spread: float = 0.05  # [1] ± share
    release_jitter: float = 0.5e-3  # [s] standard deviation
    noise_counts: float = 0.5  # [counts] encoder noise standard deviation
    # the ball tracker (sensors/ball_tracker.py); its noise and dropouts only with perturbations
    ball_sensor: bool = True  # False: the catch from the arm's encoders alone
    ball_rate_hz: float = 120.0  # [Hz]
    ball_latency: float = 0.015  # [s]
    ball_noise: float = 0.003  # [m] per axis
    ball_dropout: float = 0.05  # [1] share of frames lost
    dt: float = 1e-3  # [s] servo and simulation step (the report's sampling time)

    def __post_init__(self) -> None:
        where = "juggler campaign"
        if self.throw not in KINDS:
            raise ConfigError(f"{where}: throw {self.throw!r}; valid: {', '.join(KINDS)}")
        if self.planner not in PLANNERS:
            raise ConfigError(f"{where}: planner {self.planner!r}; valid: {', '.join(PLANNERS)}")
        if self.throws < 0:
            raise ConfigError(f"{where}: throws must be ≥ 0, got {self.throws}")
        for name in ("height", "flight_time", "dt"):
            if not getattr(self, name) > 0.0:
                raise ConfigError(f"{where}: {name} must be > 0, got {getattr(self, name)}")
        for name in ("friction_spread", "inertia_spread", "release_jitter", "noise_counts"):
            if not getattr(self, name) >= 0.0:
                raise ConfigError(f"{where}: {name} must be ≥ 0, got {getattr(self, name)}")
        self.tracker_spec()  # its own checks

    def tracker_spec(self) -> BallTrackerSpec:
        """The ball tracker as this campaign runs it (no noise nor dropouts unperturbed)."""
        on = self.perturbations
        return BallTrackerSpec(
            rate_hz=self.ball_rate_hz,
            latency_s=self.ball_latency,
            noise_m=self.ball_noise if on else 0.0,
            dropout=self.ball_dropout if on else 0.0,
        )


class Perturbation(NamedTuple):
    friction_tilt: float
    friction_pan: float
    inertia_tilt: float
    inertia_pan: float
    release_delay: float  # [s]


def plan_throw(
    config: CampaignConfig, params: RigParameters, settings: ControllerSettings
) -> tuple[ThrowPlan, Feasibility]:
    """The campaign's throw, planned and checked; InfeasibleThrowError if it must not be tried."""
    from cellctl.dynamics.juggler.geometry import ArmGeometry

    arm = ArmGeometry(params.throw_radius, params.pan_offset)
    if config.throw == "vertical":
        goal = vertical_goal(arm, config.height, params.g, params.ball_drag)
    else:
        goal = forward_goal(arm, config.flight_time, params.g, params.ball_drag)
    kwargs: dict[str, Any] = dict(dt=config.dt, limits=settings.limits)
    if config.planner == "ruckig":
        plan = plan_ruckig(goal, g=params.g, radius=params.throw_radius, **kwargs)
    else:
        plan = plan_piecewise(goal, **kwargs)
    feasibility = check(plan, params)
    feasibility.require()
    return plan, feasibility


def check_throw(config: CampaignConfig) -> None:
    """Plan and check the campaign's throw on the default rig and controller, as `Campaign`
    does: InfeasibleThrowError if it must not be tried (for a cell file, before any device)."""
    plan_throw(config, RigParameters(), ControllerSettings())


class Campaign:
    """The throws, stepped one servo period at a time."""

    def __init__(
        self,
        config: CampaignConfig,
        params: RigParameters | None = None,
        settings: ControllerSettings | None = None,
    ) -> None:
        self.config = config
        self.params = p = params or RigParameters()
        base = settings or ControllerSettings()
        self.settings = replace(
            base, ball_sensor=config.ball_sensor, ball_noise_sd=max(config.ball_noise, 1e-4)
        )
        self.plan, self.feasibility = plan_throw(config, p, self.settings)
        self.nominal = RigModels.nominal(p)
        self.rig = JugglerRig(p, config.dt, pan0=START_PAN, tilt0=START_TILT)
        self.controller = ThrowController(p, self.settings, config.dt, self.nominal)
        root = np.random.SeedSequence(config.seed)
        # spawned children depend on their index only: the first two are as without a tracker
        self._draws, noise_seed, ball_seed = (np.random.default_rng(s) for s in root.spawn(3))
        noise = config.noise_counts * p.encoder_quantum if config.perturbations else 0.0
        self._pan_encoder = Encoder(p.encoder_quantum, noise, noise_seed)
        self._tilt_encoder = Encoder(p.encoder_quantum, noise, noise_seed)
        self.tracker = BallTracker(config.tracker_spec(), ball_seed) if config.ball_sensor else None
        self.results: list[ThrowResult] = []
        self.perturbations: list[Perturbation] = []
        self._run: ThrowRun | None = None
        self._move_k = 0
        self._move_n = 0
        self._stopping = False
        self.finished = config.throws == 0
        if not self.finished:
            self._next_throw()

    # ---- stepping ------------------------------------------------------------------------

    @property
    def throwing(self) -> bool:
        """A throw is under way (not a return move)."""
        return self._run is not None

    @property
    def current(self) -> ThrowRun | None:
        """The throw under way (None during a return move)."""
        return self._run

    def step(self) -> ThrowResult | None:
        """Advance one dt; a throw's result when one ends in this step."""
        if self.finished:
            return None
        if self._run is not None:
            result = self._run.step()
            if result is None:
                return None
            self.results.append(result)
            k, self._run = self._run.k, None
            if self._stopping or len(self.results) >= self.config.throws:
                self._move_to_rest(k)
            else:
                self._move(k, START_TILT, START_PAN)
            return result
        u_pan, u_tilt = self.controller.update(
            self._move_k,
            self._pan_encoder.read(self.rig.pan[0]),
            self._tilt_encoder.read(self.rig.tilt[0]),
        )
        self.rig.step(u_pan, u_tilt)
        self._move_k += 1
        if self._move_k >= self._move_n:
            if self._stopping or len(self.results) >= self.config.throws:
                self.finished = True
            else:
                self._next_throw()
        return None

    def run(self) -> dict[str, Any]:
        """Every throw; the report section."""
        while not self.finished:
            self.step()
        return self.report()

    def stop(self) -> None:
        """Bring the arm to rest and finish (an e-stop or an operator's stop): a throw under way
        is abandoned — its ball is not waited for — and the axes brake on a ruckig move."""
        if self._stopping or self.finished:
            return
        self._stopping = True
        if self._run is not None:
            k, self._run = self._run.k, None
            self._move_to_rest(k)
        else:
            self._move_to_rest(self._move_k)

    # ---- the moves between throws ----------------------------------------------------------

    def _next_throw(self) -> None:
        c = self.config
        if c.perturbations:
            d = self._draws
            f, i = c.friction_spread, c.inertia_spread
            jitter = (
                float(
                    np.clip(
                        d.normal(0.0, c.release_jitter), -3 * c.release_jitter, 3 * c.release_jitter
                    )
                )
                if c.release_jitter
                else 0.0
            )
            pert = Perturbation(
                float(d.uniform(1 - f, 1 + f)),
                float(d.uniform(1 - f, 1 + f)),
                float(d.uniform(1 - i, 1 + i)),
                float(d.uniform(1 - i, 1 + i)),
                jitter,
            )
        else:
            pert = Perturbation(1.0, 1.0, 1.0, 1.0, 0.0)
        self.perturbations.append(pert)
        n = self.nominal
        self.rig.set_models(
            RigModels(
                scale_model(n.tilt_held, friction=pert.friction_tilt, inertia=pert.inertia_tilt),
                scale_model(n.tilt_thrown, friction=pert.friction_tilt, inertia=pert.inertia_tilt),
                scale_model(n.pan, friction=pert.friction_pan, inertia=pert.inertia_pan),
            )
        )
        self.rig.release_delay = pert.release_delay
        self._run = ThrowRun(
            self.rig,
            self.controller,
            self.plan,
            self._pan_encoder,
            self._tilt_encoder,
            tracker=self.tracker,
        )

    def _move(self, k: int, tilt_target: float, pan_target: float) -> None:
        """A ruckig move of both axes from their reference's state at sample k to rest at the
        targets [rad], then SETTLE held."""
        c, lim, dt = self.controller, self.settings.limits, self.config.dt
        tref, pref = c.tilt_ref, c.pan_ref
        assert tref is not None and pref is not None
        tilt = retarget(
            _from(tref, k),
            0,
            tilt_target,
            dt=dt,
            v_max=2.0,
            a_max=4.0 * lim.lower_acceleration,
            j_max=lim.tilt_jerk,
        )
        pan = retarget(
            _from(pref, k),
            0,
            pan_target,
            dt=dt,
            v_max=lim.pan_speed / 2,
            a_max=lim.pan_acceleration / 2,
            j_max=lim.pan_jerk,
        )
        c.start_motion(tilt, pan, holding_ball=self.rig.held)
        self._move_k = 0
        self._move_n = max(len(tilt.q), len(pan.q)) + int(SETTLE / dt)

    def _move_to_rest(self, k: int) -> None:
        """Brake both axes to rest (where each stops braking at the move's acceleration)."""
        c, lim = self.controller, self.settings.limits
        tref, pref = c.tilt_ref, c.pan_ref
        assert tref is not None and pref is not None
        (tq, tv, _), (pq, pv, _) = _state(tref, k), _state(pref, k)
        tilt_stop = tq + tv * abs(tv) / (2 * 4.0 * lim.lower_acceleration)
        pan_stop = pq + pv * abs(pv) / lim.pan_acceleration
        self._move(k, tilt_stop, pan_stop)

    # ---- the report ----------------------------------------------------------------------

    def outcome(self, index: int) -> dict[str, Any]:
        """Throw `index`'s outcome as JSON-ready values (SI units)."""
        r, pert = self.results[index], self.perturbations[index]
        return {
            "throw": index,
            "caught": r.caught,
            "distance_m": _finite(r.distance),
            "released": r.released,
            "release_time_s": _finite(r.release_time),
            "release_tilt_rad": _finite(r.release_tilt),
            "release_speed_rad_s": _finite(r.release_speed),
            "landing_m": [_finite(x) for x in r.landing],
            "predicted_landing_m": [_finite(x) for x in r.predicted_landing],
            "catch_pan_rad": r.catch_pan,
            "catch_tilt_rad": r.catch_tilt,
            "aimed_by": r.aimed_by,
            "reaims": r.reaims,
            "perturbation": pert._asdict(),
        }

    def report(self) -> dict[str, Any]:
        """The rig's section of the run report."""
        distances = np.array([r.distance for r in self.results], dtype=float)
        finite = distances[np.isfinite(distances)]
        n = len(self.results)
        caught = sum(r.caught for r in self.results)
        goal, f = self.plan.goal, self.feasibility
        stats = {
            "mean": float(finite.mean()) if len(finite) else None,
            "p95": float(np.percentile(finite, 95)) if len(finite) else None,
            "max": float(finite.max()) if len(finite) else None,
            "lost": int(n - len(finite)),  # never crossed the hoop's plane
        }
        return {
            "rig": "juggler",
            "throw": self.config.throw,
            "throws": n,
            "caught": int(caught),
            "catch_rate": caught / n if n else 0.0,
            "ball_sensor": self.config.ball_sensor,
            "landing_error_m": stats,
            "stopped_early": self._stopping and n < self.config.throws,
            "config": asdict(self.config),
            "plan": {
                "method": self.plan.method,
                "release_tilt_rad": goal.release_tilt,
                "release_speed_rad_s": goal.release_speed,
                "flight_time_s": goal.flight_time,
                "landing_m": [float(x) for x in goal.landing],
                "catch_pan_rad": goal.catch_pan,
                "catch_tilt_rad": goal.catch_tilt,
                "tilt_margin_held_nm": f.tilt_margin_held,
                "tilt_margin_after_nm": f.tilt_margin_after,
            },
            "release_error_budget": error_budget.budget(),
            "outcomes": [self.outcome(i) for i in range(n)],
        }


def _state(ref: Reference, k: int) -> tuple[float, float, float]:
    i = min(k, len(ref.q) - 1)
    moving = k < len(ref.q)
    return float(ref.q[i]), float(ref.v[i]) if moving else 0.0, float(ref.a[i]) if moving else 0.0


def _from(ref: Reference, k: int) -> Reference:
    """A one-sample reference holding the state of `ref` at k (for retarget to start from)."""
    q, v, a = _state(ref, k)
    return Reference(np.array([q]), np.array([v]), np.array([a]))


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def run_campaign(config: CampaignConfig, params: RigParameters | None = None) -> dict[str, Any]:
    """Run every throw of `config`; the report section."""
    return Campaign(config, params).run()
