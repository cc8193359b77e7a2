"""The calibration motion: the robot carries the receiver through the volume, stop and go.

The stops are spread evenly over the box (a scrambled Sobol sequence over position, tool pitch
and roll: the orientations must vary for the receiver's offset on the tool to show), ordered
into a short tour (nearest neighbour, then 2-opt, on the joints' move times), and timed with
the arm's own limits: each move is a synchronized, jerk-limited rest-to-rest ruckig profile;
then `settle_s` for the servo to come to rest (measured on the simulated plant: the tool is
below 0.05 mm/s within 10 ms of the profile's end) and `dwell_s` of tracker samples, averaged.

On the simulated cell the stop's tool pose comes from the encoders (the joint angles rounded to
their resolution) through FK, and the tracker reads the receiver there over the dwell.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import ruckig
from tqdm import tqdm

from cellctl.errors import UnreachableError
from cellctl.geometry import Array, inverse, pitch_roll_target, so3_exp, so3_log, transform
from cellctl.robots import Arm
from cellctl.sensors.tracker import SimulatedTracker


@dataclass(frozen=True)
class CollectionSpec:
    """Where and how the calibration motion goes."""

    center_B: tuple[float, float, float]  # [m] the box's centre in the robot base
    half_size: tuple[float, float, float] = (0.12, 0.12, 0.06)  # [m]
    stops: int = 90
    dwell_s: float = 0.125  # [s] tracker samples averaged at each stop
    settle_s: float = 0.05  # [s] after each move, before the dwell
    pitch_rad: float = 0.4  # [rad] tool pitch spread, ±
    roll_rad: float = 1.0  # [rad] tool roll spread, ±
    seed: int = 0

    def __post_init__(self) -> None:
        if self.stops < 1:
            raise ValueError(f"CollectionSpec.stops must be ≥ 1, got {self.stops}")
        for name in ("dwell_s", "settle_s", "pitch_rad", "roll_rad"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"CollectionSpec.{name} must be ≥ 0, got {getattr(self, name)}")
        if not all(h > 0.0 for h in self.half_size):
            raise ValueError(f"CollectionSpec.half_size must be > 0, got {self.half_size}")


class CollectionPlan(NamedTuple):
    """The stops in tour order and the time the motion takes."""

    q: Array  # (N, 5) [rad] joint angles at each stop
    move_s: Array  # (N − 1,) [s] each move's duration, stop k to k + 1
    settle_s: float  # [s] per stop
    dwell_s: float  # [s] per stop

    @property
    def motion_seconds(self) -> float:
        """[s] the whole collection: the moves, and settling and dwelling at every stop."""
        return float(self.move_s.sum() + len(self.q) * (self.settle_s + self.dwell_s))


def _limits(arm: Arm) -> tuple[Array, Array, Array]:
    joints = arm.description.joints
    return (
        np.array([j.max_velocity for j in joints]),
        np.array([j.max_acceleration for j in joints]),
        np.array([j.max_jerk for j in joints]),
    )


def _move_time_estimate(dq: Array, v: Array, a: Array, j: Array) -> Array:
    """A quick rest-to-rest time [s] for joint steps (..., n): the slowest joint's
    velocity-limited bang-bang, plus the jerk ramp."""
    d = np.abs(dq)
    t = np.where(d < v * v / a, 2.0 * np.sqrt(d / a), d / v + v / a) + a / j
    return np.asarray(t.max(axis=-1))


def _tour(cost: Array) -> list[int]:
    """A short open path through all nodes: nearest neighbour from node 0, then 2-opt."""
    n = len(cost)
    order, left = [0], set(range(1, n))
    while left:
        last = order[-1]
        nxt = min(left, key=lambda k: cost[last, k])
        order.append(nxt)
        left.remove(nxt)
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            a, b = order[i - 1], order[i]
            for k in range(i + 1, n):
                c = order[k]
                d = order[k + 1] if k + 1 < n else None
                old = cost[a, b] + (cost[c, d] if d is not None else 0.0)
                new = cost[a, c] + (cost[b, d] if d is not None else 0.0)
                if new < old - 1e-9:
                    order[i : k + 1] = order[i : k + 1][::-1]
                    improved = True
                    b = order[i]
    return order


def ruckig_move_time(q0: Array, q1: Array, v: Array, a: Array, j: Array) -> float:
    """[s] the synchronized, jerk-limited rest-to-rest move from q0 to q1."""
    n = len(q0)
    otg, inp, traj = ruckig.Ruckig(n), ruckig.InputParameter(n), ruckig.Trajectory(n)
    inp.current_position, inp.target_position = list(map(float, q0)), list(map(float, q1))
    inp.max_velocity, inp.max_acceleration = list(map(float, v)), list(map(float, a))
    inp.max_jerk = list(map(float, j))
    inp.synchronization = ruckig.Synchronization.Time
    otg.calculate(inp, traj)
    return float(traj.duration)


def plan_collection(arm: Arm, spec: CollectionSpec) -> CollectionPlan:
    """The stops (reachable ones only, `spec.stops` of them) in a short tour, timed."""
    # Imported here: scipy.stats takes 0.5 s to import, and every cell run imports this module.
    from scipy.stats import qmc

    c, h = np.asarray(spec.center_B), np.asarray(spec.half_size)
    sobol = qmc.Sobol(5, scramble=True, seed=spec.seed)
    qs: list[Array] = []
    tried = 0
    while len(qs) < spec.stops:
        if tried > 20 * spec.stops + 64:
            raise ValueError(
                f"calibration box at {spec.center_B} ± {spec.half_size} m: only {len(qs)} of "
                f"{tried} tool poses reachable; move or shrink the box"
            )
        u = 2.0 * sobol.random(1)[0] - 1.0
        tried += 1
        target = pitch_roll_target(c + h * u[:3], spec.pitch_rad * u[3], spec.roll_rad * u[4])
        try:
            qs.append(arm.ik(target)[0])
        except UnreachableError:
            continue
    q = np.array(qs)
    v, a, j = _limits(arm)
    cost = _move_time_estimate(q[:, None, :] - q[None, :, :], v, a, j)
    q = q[_tour(cost)]
    moves = np.array([ruckig_move_time(q[k], q[k + 1], v, a, j) for k in range(len(q) - 1)])
    return CollectionPlan(q, moves, spec.settle_s, spec.dwell_s)


def _mean_pose(samples: list[Array]) -> Array:
    """The mean of nearby poses: mean position, rotation averaged in the tangent space."""
    R0 = samples[0][:3, :3]
    w = np.mean([so3_log(R0.T @ s[:3, :3]) for s in samples], axis=0)
    return transform(R0 @ so3_exp(w), np.mean([s[:3, 3] for s in samples], axis=0))


def collect_samples(
    arm: Arm,
    tracker: SimulatedTracker,
    plan: CollectionPlan,
    *,
    X_BS: Array,
    X_TR: Array,
    progress: bool = False,
) -> tuple[Array, Array]:
    """(X_BT, X_SR) pairs (N, 4, 4) along the plan on the simulated cell: the encoders' tool
    pose and the tracker's reading averaged over the dwell. X_BS and X_TR are the world's
    truth, used only to make the tracker's readings."""
    resolution = np.array([j.encoder_resolution for j in arm.description.joints])
    X_SB = inverse(X_BS)
    per_stop = max(round(plan.dwell_s * tracker.spec.rate_hz), 1)
    t = 0.0  # [s] the collection's clock, for the tracker's stamps
    X_BT, X_SR = [], []
    for k, q_true in enumerate(tqdm(plan.q, desc="calibration", unit="stop", disable=not progress)):
        if k > 0:
            t += float(plan.move_s[k - 1])
        t += plan.settle_s
        q_encoders = np.round(q_true / resolution) * resolution
        X_SR_true = X_SB @ arm.fk(q_true) @ X_TR
        readings = [
            tracker.measure(t + i * tracker.period, X_SR_true).X_SR for i in range(per_stop)
        ]
        t += plan.dwell_s
        X_BT.append(arm.fk(q_encoders))
        X_SR.append(_mean_pose(readings))
    return np.array(X_BT), np.array(X_SR)
