"""The thesis's test campaign (chapter 10) on the simulated rig, in-process and deterministic:
each swing-up law from hanging rest (10.1), each stabiliser held after the pendulum-energy swing-up
(10.2), and the same with lighter tip masses (10.3). `Campaign.step()` advances one loop period,
so a device can interleave it with its bus work; `run_campaign` runs it all at once.

Per trial, from the thesis's start (section 10.1: the cart against the left end stop, the
pendulum hanging at rest, encoders and EKF reset):
- swing-up trial: the law alone until the catch trigger fires or `swing_up_timeout` passes;
  `time_to_catch_s` is when it fired.
- stabilise trial: the pendulum-energy swing-up, then the stabiliser for `hold_s` after the
  catch. `held` if the pendulum never left the stabiliser's reach; `mse_cart_m` and
  `mse_angle_rad` are the mean squares of the *measured* cart error x − x_ref [m²] and wrapped
  angle θ_w [rad²] over the final `mse_window_s` (10 s), as the thesis computes them from its
  logs; the true-state figures are given beside them (`*_true`). A hold shorter than the
  window takes the whole hold, catch transient and all; the report's `mse_window_s` is the
  window used.
- `rail_contact`: the cart hit an end stop at any time in the trial.

The summary's `targets_met` is true only when every planned trial ran and met its target:
a campaign stopped early (`stopped_early`, `trials_run` of `trials_planned`) meets none.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from cellctl.control.pendulum_common import wrap_angle
from cellctl.control.pendulum_loop import LOOP_PERIOD
from cellctl.control.pendulum_rig import RigSample, SimulatedRig
from cellctl.control.pendulum_supervisor import Mode
from cellctl.dynamics.cart_pole import CartPoleParams
from cellctl.dynamics.cart_pole_disturbance import CartPoleDisturbance
from cellctl.errors import ConfigError

SWING_UP_METHODS = ("full_energy", "pendulum_energy", "sign_based")
STABILISER_METHODS = ("pid", "lqg", "smc")
THESIS_MSE = {  # section 10.2's table: (MSE_c [m²], MSE_p [rad²])
    "pid": (2.640e-3, 20.99e-6),
    "lqg": (4.120e-3, 14.00e-6),
    "smc": (1.811e-3, 16.29e-6),
}
RIG_STATE_NAMES = (
    "t",  # [s] sim time since the campaign started (the rig's own clock with a driver)
    "x",  # [m] cart, 0 at the rail's centre, + right (the truth when simulated)
    "theta",  # [rad] pendulum from upright, unwrapped (π hanging)
    "x_dot",  # [m/s]
    "theta_dot",  # [rad/s]
    "current",  # [A] commanded motor current (setpoint · 0.0056605)
    "controller_index",  # 0 off, 1 swinging up, 2 stabilising (Mode)
    "swing_up_index",  # index into SWING_UP_METHODS of the trial's swing-up
    "stabiliser_index",  # index into STABILISER_METHODS of the trial's stabiliser
    "x_meas",  # [m] the encoder reading
    "theta_meas",  # [rad]
    "theta_wrapped",  # [rad] θ_w in (−π, π] of the reading
    "trial_index",  # 0-based trial of the campaign
    "tip_mass",  # [kg] the trial's tip mass
    "rail_length",  # [m] between the end stops (the rail is ±rail_length/2)
    "rail_contact",  # 1 if the cart hit an end stop during the trial so far
)
CATCH_TARGET_S = 10.0  # issue 8: every swing-up catches within 10 s
HOLD_TARGET_S = 30.0  # issue 8: every stabiliser holds ≥ 30 s


@dataclass(frozen=True, kw_only=True)
class CampaignSpec:
    swing_ups: tuple[str, ...] = SWING_UP_METHODS
    stabilisers: tuple[str, ...] = STABILISER_METHODS
    hold_s: float = 30.0  # [s] each stabiliser runs after its catch
    tip_mass_changes: tuple[float, ...] = (0.0, -0.026, -0.050)  # [kg], section 10.3
    swing_up_timeout: float = 20.0  # [s]
    mse_window_s: float = 10.0  # [s]
    stabiliser_swing_up: str = "pendulum_energy"  # the thesis's choice for 10.2 and 10.3

    def __post_init__(self) -> None:
        for name, known in (
            (self.swing_ups, SWING_UP_METHODS),
            (self.stabilisers, STABILISER_METHODS),
        ):
            for n in name:
                if n not in known:
                    raise ConfigError(f"campaign: {n!r} unknown; choose from {', '.join(known)}")
        if self.stabiliser_swing_up not in SWING_UP_METHODS:
            raise ConfigError(
                f"campaign: stabiliser_swing_up {self.stabiliser_swing_up!r} unknown; "
                f"choose from {', '.join(SWING_UP_METHODS)}"
            )
        if not (self.hold_s > 0 and self.swing_up_timeout > 0 and self.mse_window_s > 0):
            raise ConfigError("campaign: hold_s, swing_up_timeout and mse_window_s must be > 0 [s]")
        self._refuse_repeats()
        if not self.tip_mass_changes:
            raise ConfigError("campaign: tip_mass_changes is empty; give at least one case [kg]")
        # One method list may be empty (a campaign of swing-ups or of stabilisers only: the
        # target it leaves untested is None in the summary, so targets_met is false); the cell
        # file's [pendulum] table is held to this same rule.
        if not (self.swing_ups or self.stabilisers):
            raise ConfigError("campaign: swing_ups and stabilisers are both empty: nothing to run")

    def _refuse_repeats(self) -> None:
        """A method or a case named twice: the report keys its results by name, so the second
        would overwrite the first (and a case keep the first trial's tip mass)."""
        for key, names in (("swing_ups", self.swing_ups), ("stabilisers", self.stabilisers)):
            repeated = sorted({n for n in names if names.count(n) > 1})
            if repeated:
                raise ConfigError(f"campaign: {key} names {', '.join(repeated)} more than once")
        seen: dict[str, float] = {}
        for change in self.tip_mass_changes:
            name = case_name(change)
            if name in seen:
                raise ConfigError(
                    f"campaign: tip_mass_changes {seen[name]:g} and {change:g} kg are the same "
                    f"case {name!r} (cases are named to the gram); give each case once"
                )
            seen[name] = change

    @property
    def mse_window_used_s(self) -> float:
        """[s] the window the MSE is taken over: the final mse_window_s of the hold, or the
        whole hold (its catch transient included) when the hold is shorter."""
        return min(self.hold_s, self.mse_window_s)

    @property
    def trial_count(self) -> int:
        """The trials of the campaign: per case, each swing-up and each stabiliser."""
        return len(self.tip_mass_changes) * (len(self.swing_ups) + len(self.stabilisers))


def case_name(change: float) -> str:
    """ "nominal", "minus_26g", "plus_10g" … for a tip-mass change [kg]."""
    grams = round(change * 1000.0)
    if grams == 0:
        return "nominal"
    return f"{'minus' if grams < 0 else 'plus'}_{abs(grams)}g"


@dataclass
class Trial:
    """One run of the rig and what it measured so far."""

    kind: str  # "swing_up" or "stabilise"
    swing_up: str
    stabiliser: str
    tip_mass_change: float  # [kg]
    rig: SimulatedRig
    spec: CampaignSpec
    t_catch: float | None = None
    t_drop: float | None = None
    contacts: int = 0
    window: list[tuple[float, float, float, float]] = field(default_factory=list)
    done: bool = False

    def step(self) -> RigSample:
        s = self.rig.loop_step()
        self.contacts += s.contact
        if self.t_catch is None and s.out.mode is Mode.STABILISE:
            self.t_catch = s.t
        if self.kind == "swing_up":
            self.done = self.t_catch is not None or s.t >= self.spec.swing_up_timeout
            return s
        if self.t_catch is None:
            self.done = s.t >= self.spec.swing_up_timeout
            return s
        if s.out.mode is not Mode.STABILISE:  # dropped: out of the stabiliser's reach
            self.t_drop = s.t
            self.done = True
            return s
        end = self.t_catch + self.spec.hold_s
        if s.t > end - self.spec.mse_window_s:
            x_ref = self.rig.supervisor.x_ref
            self.window.append(
                (
                    s.x_meas - x_ref,
                    wrap_angle(s.theta_meas),
                    s.truth.x - x_ref,
                    wrap_angle(s.truth.theta),
                )
            )
        self.done = s.t >= end
        return s

    def result(self) -> dict[str, Any]:
        base: dict[str, Any] = {
            "tip_mass_kg": round(self.rig.truth.tip_mass, 6),
            "rail_contact": self.contacts > 0,
            "sim_time_s": round(self.rig.time, 3),
        }
        caught = self.t_catch
        if self.kind == "swing_up":
            return {
                "swing_up": self.swing_up,
                "swung_up": caught is not None,
                "time_to_catch_s": None if caught is None else round(caught, 3),
                **base,
            }
        held_s = 0.0 if caught is None else (self.t_drop or self.rig.time) - caught
        held = caught is not None and self.t_drop is None and held_s >= self.spec.hold_s - 1e-9

        def mean_sq(k: int) -> float | None:
            if not held or not self.window:
                return None
            return sum(w[k] ** 2 for w in self.window) / len(self.window)

        return {
            "stabiliser": self.stabiliser,
            "swing_up": self.swing_up,
            "caught": caught is not None,
            "time_to_catch_s": None if caught is None else round(caught, 3),
            "held": held,
            "held_s": round(held_s, 3),
            "mse_cart_m": mean_sq(0),
            "mse_angle_rad": mean_sq(1),
            "mse_cart_m_true": mean_sq(2),
            "mse_angle_rad_true": mean_sq(3),
            **base,
        }


def _plan(spec: CampaignSpec) -> list[tuple[str, str, str, float]]:
    plan = []
    for change in spec.tip_mass_changes:
        plan += [("swing_up", s, "lqg", change) for s in spec.swing_ups]
        plan += [("stabilise", spec.stabiliser_swing_up, s, change) for s in spec.stabilisers]
    return plan


class Campaign:
    """The trials of a spec, run one loop period at a time. `on_trial(result)` is told each
    trial's result as it ends; `summary()` is the report section once `done`."""

    def __init__(
        self,
        spec: CampaignSpec | None = None,
        params: CartPoleParams | None = None,
        *,
        on_trial: Callable[[dict[str, Any]], None] | None = None,
        on_sample: Callable[[Trial, RigSample], None] | None = None,
        disturbance: CartPoleDisturbance | None = None,
    ) -> None:
        self.spec = spec or CampaignSpec()
        self.params = params or CartPoleParams()
        self.disturbance = disturbance or CartPoleDisturbance()  # off unless given
        self.on_trial = on_trial
        self.on_sample = on_sample
        self._plan = _plan(self.spec)
        self.results: list[dict[str, Any]] = []
        self.trial: Trial | None = None
        self._next = 0
        self.sim_time = 0.0  # [s] over every trial so far
        self._latest: tuple[Trial, RigSample] | None = None
        self._halted = False

    @property
    def done(self) -> bool:
        return self._halted or (self.trial is None and self._next >= len(self._plan))

    def halt(self) -> None:
        """Control off, current 0, no further trials (the trial under way is not reported)."""
        if self.trial is not None:
            self.trial.rig.enable(False)
            self.trial.rig.plant.step(0.0)
            self.trial = None
        self._halted = True

    def latest_values(self) -> tuple[float, ...] | None:
        """The newest loop period as the values of RIG_STATE_NAMES, or None before the first."""
        if self._latest is None:
            return None
        trial, s = self._latest
        return (
            self.sim_time,
            s.truth.x,
            s.truth.theta,
            s.truth.x_dot,
            s.truth.theta_dot,
            s.out.current,
            float(int(s.out.mode)),
            float(SWING_UP_METHODS.index(trial.swing_up)),
            float(STABILISER_METHODS.index(trial.stabiliser)),
            s.x_meas,
            s.theta_meas,
            wrap_angle(s.theta_meas),
            float(self.trial_index),
            trial.rig.truth.tip_mass,
            trial.rig.truth.rail_length,
            1.0 if trial.contacts else 0.0,
        )

    @property
    def trial_index(self) -> int:
        """0-based index of the trial under way (len(plan) when done)."""
        return self._next - (0 if self.trial is None else 1)

    @property
    def trial_count(self) -> int:
        return len(self._plan)

    def _start(self) -> Trial:
        kind, swing_up, stabiliser, change = self._plan[self._next]
        self._next += 1
        truth = self.params.with_tip_mass_change(change) if change else self.params
        rig = SimulatedRig(
            truth,
            self.params,
            swing_up=swing_up,
            stabiliser=stabiliser,
            disturbance=self.disturbance,
            disturbance_stream=self._next - 1,  # the trial index: its own stream of the seed
        )
        rig.start_hanging_at_left()
        rig.enable(True)
        return Trial(kind, swing_up, stabiliser, change, rig, self.spec)

    def step(self) -> RigSample | None:
        """One loop period of the trial under way (starting the next if need be); None when
        the campaign is done."""
        if self.done:
            return None
        if self.trial is None:
            self.trial = self._start()
        trial = self.trial
        sample = trial.step()
        self.sim_time += LOOP_PERIOD
        self._latest = (trial, sample)
        if self.on_sample is not None:
            self.on_sample(trial, sample)
        if trial.done:
            result = {
                "event": trial.kind,
                "case": case_name(trial.tip_mass_change),
                **trial.result(),
            }
            self.results.append(result)
            self.trial = None
            if self.on_trial is not None:
                self.on_trial(result)
        return sample

    def summary(self) -> dict[str, Any]:
        out = summarize(self.results, self.spec)
        if self.disturbance.active:
            out["disturbance"] = dataclasses.asdict(self.disturbance)
        return out


def summarize(results: Sequence[dict[str, Any]], spec: CampaignSpec) -> dict[str, Any]:
    """The report section: per tip-mass case, `swung_up` and `time_to_catch_s` per swing-up
    law, `mse_cart_m` and `mse_angle_rad` per stabiliser, the rail contact flags, and whether
    issue 8's targets are met — judged over the trials the spec plans, so a campaign that
    ended before all of them ran (`stopped_early`) has `targets_met` false and `swung_up`
    false unless every planned swing-up ran and caught (None when none is planned)."""
    cases: dict[str, Any] = {}
    for r in results:
        case = cases.setdefault(
            r["case"],
            {"tip_mass_kg": r["tip_mass_kg"], "swung_up": {}, "time_to_catch_s": {},
             "rail_contact": {}, "mse_cart_m": {}, "mse_angle_rad": {}, "held": {},
             "held_s": {}, "mse_cart_m_true": {}, "mse_angle_rad_true": {}},
        )  # fmt: skip
        if r["event"] == "swing_up":
            key = r["swing_up"]
            case["swung_up"][key] = r["swung_up"]
            case["time_to_catch_s"][key] = r["time_to_catch_s"]
            case["rail_contact"][f"swing_up:{key}"] = r["rail_contact"]
        else:
            key = r["stabiliser"]
            for name in ("held", "held_s", "mse_cart_m", "mse_angle_rad", "mse_cart_m_true",
                         "mse_angle_rad_true"):  # fmt: skip
                case[name][key] = r[name]
            case["rail_contact"][f"stabilise:{key}"] = r["rail_contact"]
    for case in cases.values():
        case["targets"] = _targets(case, spec)
    planned = [case_name(change) for change in spec.tip_mass_changes]
    stopped_early = len(results) < spec.trial_count
    swung_up = all(
        cases.get(name, {}).get("swung_up", {}).get(law) is True
        for name in planned
        for law in spec.swing_ups
    )
    targets_met = not stopped_early and all(
        name in cases and cases[name]["targets"]["all"] for name in planned
    )
    return {
        "rig": "pendulum",
        "cases": cases,
        "swung_up": swung_up if spec.swing_ups else None,
        "targets_met": targets_met,
        "trials_planned": spec.trial_count,
        "trials_run": len(results),
        "stopped_early": stopped_early,
        "thesis_mse": {
            k: {"mse_cart_m": v[0], "mse_angle_rad": v[1]} for k, v in THESIS_MSE.items()
        },
        "hold_s": spec.hold_s,
        "mse_window_s": spec.mse_window_used_s,
    }


def _targets(case: dict[str, Any], spec: CampaignSpec) -> dict[str, bool | None]:
    """Issue 8's targets for one case, over every trial the spec plans for it: a trial that
    did not run fails its target; a target no trial tests (no swing-up, or no stabiliser,
    planned) is None, and `all` is true only when each is true."""

    def caught_in_time(law: str) -> bool:
        t = case["time_to_catch_s"].get(law)
        return t is not None and t <= CATCH_TARGET_S

    def held_within_mse(name: str) -> bool:
        if name not in case["held"]:
            return False
        mse = case["mse_angle_rad"][name]
        ok = case["held"][name] and case["held_s"][name] >= HOLD_TARGET_S and mse is not None
        return (
            bool(ok and mse <= THESIS_MSE[name][1])
            and not case["rail_contact"][f"stabilise:{name}"]
        )

    catch = all(caught_in_time(law) for law in spec.swing_ups) if spec.swing_ups else None
    hold = (
        spec.hold_s >= HOLD_TARGET_S and all(held_within_mse(n) for n in spec.stabilisers)
        if spec.stabilisers
        else None
    )
    out: dict[str, bool | None] = {"catch_within_10s": catch, "hold_30s_mse_no_rail": hold}
    out["all"] = all(v is True for v in out.values())
    return out


def run_campaign(
    spec: CampaignSpec | None = None,
    params: CartPoleParams | None = None,
    disturbance: CartPoleDisturbance | None = None,
) -> dict[str, Any]:
    """The whole campaign at once; the report section."""
    campaign = Campaign(spec, params, disturbance=disturbance)
    while campaign.step() is not None:
        pass
    return campaign.summary()


def main() -> None:  # pragma: no cover - `python -m cellctl.control.pendulum_campaign`
    print(json.dumps(run_campaign(), indent=2))


if __name__ == "__main__":  # pragma: no cover
    main()
