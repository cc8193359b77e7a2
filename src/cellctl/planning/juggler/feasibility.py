"""Is a throw plan within what the motors can do? The report's Figs. 11-14 as a check.

For each axis the torque the plan needs, from the controller's model (Eq. 9 of the report, with
this rig's friction and gravity),

    τ_req = J·q̈_ref + friction(q̇_ref) + gravity(q_ref)

is held against the speed-torque line (Fig. 12, Eq. 10; parameters.py) and the amplifier's
range. While the ball is in the cradle the plan may use only `reserve` (90 %) of the line, the
rest left to the feedback that corrects a real rig's differences; after the release (Fig. 14's
"shortened" view) the whole line. Besides torque, a throw is refused when

- either axis's reference is faster than its maximum speed (Table 1: tilt 12.8 rad/s, pan
  6.0 rad/s; RigParameters.tilt_max_speed, pan_max_speed), a limit of its own: the line alone
  lets the tilt reach 16.07 rad/s at no load;

- the pouch would let the ball go before the release (its push, r·θ̈ + g·sin θ, < 0), or would
  keep it after;
- either axis is not back at rest on its catch pose `ready_before` [s] before the ball is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cellctl.dynamics.juggler.parameters import RigParameters
from cellctl.dynamics.juggler.rig import RigModels
from cellctl.effects import AxisModel
from cellctl.geometry import Array
from cellctl.planning.juggler.plan import Reference, ThrowPlan
from cellctl.planning.juggler.release import InfeasibleThrowError

RESERVE = 0.9  # share of the line the plan may use while the ball is held
READY_BEFORE = 0.1  # [s] axes at rest on the catch pose this long before the ball arrives


@dataclass(frozen=True)
class AxisDemand:
    """One axis's needed torque against its limits, (N,) arrays over the plan."""

    torque: Array  # [N·m] τ_req
    upper: Array  # [N·m] the most positive torque available at the reference speed
    lower: Array  # [N·m] the most negative
    speed: Array  # [rad/s] the reference speed

    def margin(self, scale: Array) -> Array:
        """[N·m] distance of τ_req inside the limits scaled by `scale` (negative: outside)."""
        return np.minimum(scale * self.upper - self.torque, self.torque - scale * self.lower)


@dataclass(frozen=True)
class Feasibility:
    feasible: bool
    problems: tuple[str, ...]  # why not, each naming the axis, the phase and the time
    tilt: AxisDemand
    pan: AxisDemand
    release_index: int
    contact: Array  # (N,) [m/s²] the pouch's push per unit ball mass on the reference
    tilt_margin_held: float  # [N·m] least margin while the ball is held (within the reserve)
    tilt_margin_after: float  # [N·m] least margin after the release

    def require(self) -> None:
        """Raise InfeasibleThrowError naming every problem, if there is one."""
        if not self.feasible:
            raise InfeasibleThrowError("throw refused before motion: " + "; ".join(self.problems))


def _limits(model: AxisModel, v: Array) -> tuple[Array, Array]:
    """The most positive and negative actuator torque [N·m] at speeds v (N,)."""
    big = np.full_like(v, 1e9)
    upper = np.asarray(model.actuator_torque(big, v))
    lower = np.asarray(model.actuator_torque(-big, v))
    return upper, lower


def _demand(models: list[tuple[AxisModel, slice]], ref: Reference, volts: float) -> AxisDemand:
    n = len(ref.q)
    torque, upper, lower = np.empty(n), np.empty(n), np.empty(n)
    for model, part in models:
        q, v, a = ref.q[part], ref.v[part], ref.a[part]
        torque[part] = model.inertia * a + np.asarray(model.force_torque(q, v))
        hi, lo = _limits(model, v)
        cap = abs(model.gain) * volts
        upper[part], lower[part] = np.minimum(hi, cap), np.maximum(lo, -cap)
    return AxisDemand(torque, upper, lower, ref.v.copy())


def _settled_at(ref: Reference, target: float, dt: float) -> float:
    """[s] from which the reference stays at rest on `target`."""
    moving = (np.abs(ref.v) > 1e-6) | (np.abs(ref.q - target) > 1e-4)
    idx = np.flatnonzero(moving)
    return 0.0 if len(idx) == 0 else (int(idx[-1]) + 1) * dt


def _first(mask: NDArray[np.bool_], dt: float) -> str:
    return f"{int(np.flatnonzero(mask)[0]) * dt:.3f} s"


def check(
    plan: ThrowPlan,
    params: RigParameters,
    models: RigModels | None = None,
    *,
    reserve: float = RESERVE,
    ready_before: float = READY_BEFORE,
) -> Feasibility:
    """The feasibility of `plan` for a rig the controller models as `models` (default nominal)."""
    m = models or RigModels.nominal(params)
    k, dt, n = plan.release_index, plan.dt, plan.n
    held, thrown = slice(0, k), slice(k, n)
    tilt = _demand([(m.tilt_held, held), (m.tilt_thrown, thrown)], plan.tilt, params.voltage_limit)
    pan = _demand([(m.pan, slice(0, n))], plan.pan, params.voltage_limit)
    scale = np.where(np.arange(n) < k, reserve, 1.0)
    tilt_margin, pan_margin = tilt.margin(scale), pan.margin(scale)
    r = params.throw_radius
    contact = r * plan.tilt.a + params.g * np.sin(plan.tilt.q)
    problems: list[str] = []
    over_held = tilt_margin[held] < 0.0
    if over_held.any():
        problems.append(
            f"tilt needs more than {reserve:.0%} of the speed-torque line with the ball held "
            f"(from {_first(over_held, dt)}, worst by {-tilt_margin[held].min():.3f} N·m)"
        )
    over_after = tilt_margin[thrown] < 0.0
    if over_after.any():
        problems.append(
            f"tilt needs more than the speed-torque line after the release (from "
            f"{(k + int(np.flatnonzero(over_after)[0])) * dt:.3f} s, worst by "
            f"{-tilt_margin[thrown].min():.3f} N·m)"
        )
    if (pan_margin < 0.0).any():
        problems.append(
            f"pan needs more than the speed-torque line (from {_first(pan_margin < 0, dt)})"
        )
    for name, ref, limit in (
        ("tilt", plan.tilt, params.tilt_max_speed),
        ("pan", plan.pan, params.pan_max_speed),
    ):
        too_fast = np.abs(ref.v) > limit
        if too_fast.any():
            problems.append(
                f"{name} speed reaches {float(np.abs(ref.v).max()):.2f} rad/s, above its "
                f"{limit} rad/s maximum (Table 1), from {_first(too_fast, dt)}"
            )
    early = contact[: k - 1] < 0.0  # the release sample itself is the zero crossing
    if early.any():
        problems.append(f"the ball would leave the cradle early, at {_first(early, dt)}")
    if k + 1 < n and contact[k + 1] >= 0.0:
        problems.append("the ball would not leave the cradle at the release")
    ready = plan.catch_time - ready_before
    for name, ref, target in (
        ("tilt", plan.tilt, plan.goal.catch_tilt),
        ("pan", plan.pan, plan.goal.catch_pan),
    ):
        settled = _settled_at(ref, target, dt)
        if settled > ready:
            problems.append(
                f"{name} reaches its catch pose at {settled:.3f} s, after {ready:.3f} s "
                f"({ready_before} s before the ball at {plan.catch_time:.3f} s)"
            )
    return Feasibility(
        not problems,
        tuple(problems),
        tilt,
        pan,
        k,
        contact,
        float(tilt_margin[held].min()) if k else float("inf"),
        float(tilt_margin[thrown].min()),
    )
