"""`cellctl bench bus`: tracker sample → robot setpoint latency over Zenoh, beside raw Zenoh.

Two real processes on tcp/127.0.0.1 (peer mode, scouting off, as a cell runs): this one plays
the tracker, a child (``python -m cellctl.bench.bus --role robot``) the robot device. Two legs
alternate, evenly spaced (a pose, half a period later a ping), so both see the same load:

- cellctl: the tracker stamps a `PoseSample` (X_SR on a circle), builds and encodes it and puts
  it. The robot reacts in its subscriber callback (event-driven, see docs/bus-latency.md): the
  bus decodes and validates it, `RobotCore.tracker_sample` folds it into the palette estimator,
  the setpoint X_BP̂(now)·p_P goes through `Arm.ik` (nearest the last solution, as
  `JointTargets` does), and a `JointState` with the sample's stamp is built, encoded and put.
  The tracker's bus decodes and validates it; now − stamp is the round trip.
- raw: the same two sessions, publishers declared with the same encoding, payloads of the same
  sizes (an 8-byte stamp padded to the encoded PoseSample out, to the encoded JointState back);
  the robot's callback answers at once. No codec, no validation, no work.

Both processes stamp each stage on the host's monotonic clock, so the round trip splits into
tracker build+encode, the wire out (zenoh, and for cellctl the decode and validation), the
estimator, the IK, the reply's build+encode and the wire back. (`Publisher.put` is a type
check, `encode` and `put_raw`; the bench calls the last two to stamp between them.) Last, the
child runs a 1 kHz servo loop (`ArmLoop.tick` each period) and reports its period error.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from cellctl.bus import Bus, BusConfig, BusError, JointState, PoseSample, encode, key, now
from cellctl.bus.codec import ENCODING
from cellctl.demo import DEFAULT_X_BP
from cellctl.devices.streams import pose_matrix
from cellctl.geometry import Array, pitch_roll_target
from cellctl.robots import Arm, load_arm

CELL = "bench"
ROBOT = "crs-a255"
RADIUS = 0.05  # [m] circle the tracked palette follows
CIRCLE_PERIOD = 2.0  # [s]
WARMUP = 0.3  # [s] of samples dropped at the start (estimator settling, caches)
START_TIMEOUT = 20.0  # [s] for the child to come up
SERVO_RATE = 1000.0  # [Hz]
SPIN = 200e-6  # [s] busy-wait this long before each servo deadline
X_BS = DEFAULT_X_BP  # [m] the tracker source in B: the palette frame of `cellctl demo`
P_P = np.zeros(3)  # [m] the task point the pen steers to, in the palette frame
POSE_KEY = key(CELL, "tracker", "pose")
SETPOINT_KEY = key(CELL, "robot", "setpoint")
PING_KEY = key(CELL, "tracker", "ping")
PONG_KEY = key(CELL, "robot", "pong")
STAMP = struct.Struct("<d")

RT_BUS = "round trip, cellctl (sample → IK setpoint → back)"
RT_RAW = "round trip, raw zenoh (same sizes)"
RT_LAYER = "round trip, cellctl less estimator + IK"
SEND_BUS = "tracker: PoseSample built, encoded"
SEND_RAW = "tracker: stamp packed (raw)"
OUT_BUS = "out: put → robot callback (decoded, valid)"
OUT_RAW = "out: put → robot callback (raw)"
STAGE_ESTIMATE = "robot: estimator update"
STAGE_IK = "robot: X_BP̂(now) and IK"
REPLY_BUS = "robot: JointState built, encoded"
REPLY_RAW = "robot: reply padded (raw)"
BACK_BUS = "back: put → tracker callback (decoded, valid)"
BACK_RAW = "back: put → tracker callback (raw)"
ROWS = (
    RT_BUS,
    RT_RAW,
    RT_LAYER,
    SEND_BUS,
    SEND_RAW,
    OUT_BUS,
    OUT_RAW,
    STAGE_ESTIMATE,
    STAGE_IK,
    REPLY_BUS,
    REPLY_RAW,
    BACK_BUS,
    BACK_RAW,
)
BASELINES = {
    RT_BUS: RT_RAW,
    RT_LAYER: RT_RAW,
    SEND_BUS: SEND_RAW,
    OUT_BUS: OUT_RAW,
    REPLY_BUS: REPLY_RAW,
    BACK_BUS: BACK_RAW,
}
TARGET_RATIO_P99 = 1.5  # cellctl round trip / raw round trip at p99
TARGET_JITTER_P99 = 200e-6  # [s] servo period error at 1 kHz


def tracker_sample(t: float) -> PoseSample:
    """The tracker's X_SR at t [s]: a translation on a circle of RADIUS, no rotation."""
    angle = 2.0 * math.pi * t / CIRCLE_PERIOD
    return PoseSample(
        stamp=t,
        position=(RADIUS * math.cos(angle), RADIUS * math.sin(angle), 0.0),
        quaternion=(0.0, 0.0, 0.0, 1.0),
        parent="S",
        child="R",
    )


def payload_sizes(arm: Arm) -> tuple[int, int]:
    """[B] of an encoded PoseSample and of the robot's encoded JointState setpoint (the float
    digits vary by a few bytes from sample to sample; these are typical)."""
    sample = tracker_sample(1234.56789)
    q = arm.ik(pitch_roll_target(X_BS[:3, 3] + [RADIUS * 0.6, RADIUS * 0.8, 0.0], 0.0, 0.0))[0]
    setpoint = JointState(stamp=sample.stamp, q=tuple(q.tolist()))
    return len(encode(sample)), len(encode(setpoint))


# ------------------------------------------------------------------------------------ child


class _Point(NamedTuple):
    p_P: Array  # (3,) [m]
    v_P: Array  # (3,) [m/s]
    pen_down: bool


_STILL = np.zeros(3)


class _HoldPoint:
    """A task holding the pen on P_P (the robot core wants a task; only X_BP̂ is used here)."""

    duration = math.inf

    def at(self, t: float) -> _Point:
        return _Point(P_P, _STILL, True)


def _servo_jitter(arm: Arm, seconds: float) -> list[float]:
    """Period errors [s] of a 1 kHz loop running ArmLoop.tick each period."""
    return [float(e) for e in servo_period_errors(servo_period_starts(arm, seconds))]


def servo_period_errors(starts: Array) -> Array:
    """Each period's error [s], signed: its length less 1/SERVO_RATE, from its start times."""
    errors: Array = np.diff(starts) - 1.0 / SERVO_RATE
    return errors


def servo_period_starts(arm: Arm, seconds: float) -> Array:
    """When each period of a 1 kHz loop running ArmLoop.tick began [s, time.perf_counter]."""
    from cellctl.control.arm_loop import ArmLoop, ArmLoopConfig

    q0 = arm.ik(pitch_roll_target(X_BS[:3, 3] + [RADIUS, 0.0, 0.0], 0.0, 0.0))[0]
    loop = ArmLoop(arm, q0, ArmLoopConfig(rate_hz=SERVO_RATE))
    period = 1.0 / SERVO_RATE
    n = max(2, int(seconds * SERVO_RATE))
    starts = np.empty(n)
    clock = time.perf_counter
    t0 = clock() + period
    for k in range(n):
        deadline = t0 + k * period
        remaining = deadline - clock()
        if remaining > SPIN:
            time.sleep(remaining - SPIN)
        while clock() < deadline:
            pass
        starts[k] = clock()
        loop.tick(q0)
    return starts


class SampleWork:
    """What the robot does with each pose sample, in its stages: fold it into the palette
    estimator (`RobotCore.tracker_sample`), steer the pen to X_BP̂(t)·p_P through `Arm.ik`
    nearest the last solution (as `JointTargets` does), encode the setpoint."""

    def __init__(self, arm: Arm) -> None:
        from cellctl.devices.robot_core import RobotCore, default_home

        self.arm = arm
        self.core = RobotCore(
            arm, _HoldPoint(), X_BS=X_BS, X_RP=np.eye(4), q_home=default_home(arm)
        )
        self._q_last: Array | None = None

    def estimate(self, sample: PoseSample) -> None:
        self.core.tracker_sample(sample.stamp, pose_matrix(sample))

    def solve(self, t: float) -> Array:
        """The joint setpoint (5,) [rad] at cell time t [s]."""
        X_BP = self.core.X_BP(t)
        p_B = X_BP[:3, :3] @ P_P + X_BP[:3, 3]
        q: Array = self.arm.ik(pitch_roll_target(p_B, 0.0, 0.0), self._q_last)[0]
        self._q_last = q
        return q

    @staticmethod
    def reply(stamp: float, q: Array) -> bytes:
        return encode(JointState(stamp=stamp, q=tuple(q.tolist())))


def robot_main(port: int, servo_seconds: float, pong_bytes: int) -> int:
    """The robot device: an IK setpoint for each pose sample, a raw echo for each ping; on
    'done' on stdin, the servo loop, then one JSON summary line on stdout."""
    arm = load_arm(ROBOT)
    work = SampleWork(arm)
    stages: list[tuple[float, float, float, float, float]] = []
    raw: list[tuple[float, float, float]] = []
    lock = threading.Lock()
    with Bus(BusConfig.connector(port)) as bus:
        setpoints = bus.publisher(SETPOINT_KEY, JointState)

        def on_pose(sample: PoseSample) -> None:
            t_in = now()  # decoded and validated by the bus
            work.estimate(sample)
            t_estimated = now()
            q = work.solve(t_estimated)
            t_solved = now()
            payload = work.reply(sample.stamp, q)
            t_put = now()
            setpoints.put_raw(payload)  # put() is a type check, encode and put_raw
            with lock:
                stages.append((sample.stamp, t_in, t_estimated, t_solved, t_put))

        session = bus._session  # the bus's own session, for the raw leg
        pong = session.declare_publisher(PONG_KEY, encoding=ENCODING)
        pad = bytes(pong_bytes - STAMP.size)

        def on_ping(sample: Any) -> None:
            stamp = sample.payload.to_bytes()[: STAMP.size]
            t_in = now()  # the payload read, as the bus's callback has it decoded
            payload = stamp + pad
            t_put = now()
            pong.put(payload)
            with lock:
                raw.append((STAMP.unpack(stamp)[0], t_in, t_put))

        ping = session.declare_subscriber(PING_KEY, on_ping)
        bus.subscribe(POSE_KEY, PoseSample, on_pose)
        bus.declare_alive(CELL, "robot")
        command = sys.stdin.readline().strip()
        ping.undeclare()
        pong.undeclare()
        if command != "done":
            return 1
    jitter = _servo_jitter(arm, servo_seconds)
    with lock:
        summary = {"stages": stages, "raw": raw, "jitter": jitter}
    sys.stdout.write(json.dumps(summary) + "\n")
    sys.stdout.flush()
    return 0


# ----------------------------------------------------------------------------------- parent


class Row(NamedTuple):
    name: str
    samples: Array  # (k,) [s]

    def percentile(self, p: float) -> float:
        return float(np.percentile(self.samples, p))


@dataclass(frozen=True)
class BusBenchReport:
    rows: list[Row]
    jitter: Array  # (k,) [s] servo period errors
    rate_hz: float
    seconds: float
    sizes: tuple[int, int]  # [B] payload out (pose) and back (setpoint), both legs
    sent: int  # samples per leg
    lost: tuple[int, int]  # samples with no answer: cellctl, raw
    overlaps: int  # round trips still in flight when the next sample was sent

    def row(self, name: str) -> Row:
        return next(r for r in self.rows if r.name == name)

    def ratio(self, name: str, p: float) -> float:
        """`name`'s percentile p over its baseline's [-]."""
        return self.row(name).percentile(p) / self.row(BASELINES[name]).percentile(p)

    def table(self) -> str:
        lines = [
            f"{'':<46} {'p50 µs':>8} {'p90 µs':>8} {'p99 µs':>8} {'n':>6}   ×raw p50  ×raw p99"
        ]
        for r in self.rows:
            ratios = ""
            if r.name in BASELINES:
                ratios = f"   {self.ratio(r.name, 50):7.2f}×  {self.ratio(r.name, 99):7.2f}×"
            lines.append(
                f"{r.name:<46} {r.percentile(50) * 1e6:>8.1f} {r.percentile(90) * 1e6:>8.1f} "
                f"{r.percentile(99) * 1e6:>8.1f} {len(r.samples):>6}{ratios}"
            )
        return "\n".join(lines)

    def busy(self) -> bool:
        """Whether the machine got in the way: more than 2 % of the round trips ran into the
        next sample (or got no answer), so the tails say more about the load than the bus."""
        return self.overlaps + sum(self.lost) > 0.02 * self.sent

    def ratio_line(self) -> str:
        p99 = self.ratio(RT_BUS, 99)
        verdict = "met" if p99 <= TARGET_RATIO_P99 else "not met"
        return (
            f"ratio cellctl / raw round trip: p50 {self.ratio(RT_BUS, 50):.2f}×, p99 {p99:.2f}× "
            f"(target ≤ {TARGET_RATIO_P99:g}× at p99: {verdict}); bus layer alone "
            f"(less estimator + IK): p50 {self.ratio(RT_LAYER, 50):.2f}×, "
            f"p99 {self.ratio(RT_LAYER, 99):.2f}×"
        )

    def jitter_line(self) -> str:
        e = np.abs(self.jitter) * 1e6
        p99 = float(np.percentile(e, 99))
        verdict = "met" if p99 <= TARGET_JITTER_P99 * 1e6 else "not met"
        return (
            f"servo loop at {SERVO_RATE:,.0f} Hz (ArmLoop.tick each period), |period error| "
            f"over {len(e)} periods: p50 {np.percentile(e, 50):.1f} µs, "
            f"p90 {np.percentile(e, 90):.1f} µs, p99 {p99:.1f} µs, max {e.max():.1f} µs "
            f"(target p99 ≤ {TARGET_JITTER_P99 * 1e6:.0f} µs: {verdict})"
        )


def _stream(
    rate_hz: float, seconds: float, puts: Sequence[tuple[float, Callable[[float], None]]]
) -> int:
    """For `seconds`, once per period of rate_hz, call each put(now()) of `puts` at its offset
    (a fraction of the period), on absolute deadlines; the number of periods."""
    period = 1.0 / rate_hz
    start = now() + period
    n = max(1, int(seconds * rate_hz))
    for k in range(n):
        for offset, put in puts:
            delay = start + (k + offset) * period - now()
            if delay > 0.0:
                time.sleep(delay)
            put(now())
    return n


def _overlaps(*legs: dict[float, float]) -> int:
    """How many round trips were still in flight when the next sample (of either leg) was sent;
    `legs` map stamp → answer time."""
    trips = sorted(item for leg in legs for item in leg.items())
    return sum(1 for (_, end), (start, _) in itertools.pairwise(trips) if end > start)


def _start_hub() -> tuple[Bus, int]:
    import socket

    for _attempt in range(5):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            probe.bind(("127.0.0.1", 0))
            port = int(probe.getsockname()[1])
        try:
            return Bus(BusConfig.listener(port)), port
        except BusError:
            continue
    raise BusError("no free loopback port after 5 attempts")


def _array(values: list[float], what: str) -> Array:
    if not values:
        raise BusError(f"no {what} came back from the robot process")
    return np.asarray(values, dtype=float)


def run(
    *, rate_hz: float = 300.0, seconds: float = 4.0, servo_seconds: float = 3.0
) -> BusBenchReport:
    """Both legs interleaved at `rate_hz` for `seconds`, then `servo_seconds` of the 1 kHz
    servo loop in the robot process."""
    arm = load_arm(ROBOT)
    ping_bytes, pong_bytes = payload_sizes(arm)
    bus, port = _start_hub()
    command = [sys.executable, "-m", "cellctl.bench.bus", "--role", "robot"]
    command += ["--port", str(port), "--servo-seconds", str(servo_seconds)]
    command += ["--pong-bytes", str(pong_bytes)]
    try:
        child = subprocess.Popen(
            command,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
    except OSError:
        bus.close()
        raise
    back: dict[float, float] = {}  # stamp → when the setpoint was back (decoded)
    raw_back: dict[float, float] = {}  # stamp → when the pong was back
    put: dict[float, float] = {}  # stamp → when the tracker's put was called
    raw_put: dict[float, float] = {}
    try:
        with bus:
            watcher = bus.watch_devices(CELL)
            if not watcher.wait("robot", timeout=START_TIMEOUT):
                raise BusError(f"the robot process never came up in {START_TIMEOUT:g} s")

            def on_setpoint(message: JointState) -> None:
                back[message.stamp] = now()

            def on_pong(sample: Any) -> None:
                t = now()
                raw_back[STAMP.unpack_from(sample.payload.to_bytes())[0]] = t

            bus.subscribe(SETPOINT_KEY, JointState, on_setpoint)
            session = bus._session  # the same session, for the raw leg
            pong_sub = session.declare_subscriber(PONG_KEY, on_pong)
            poses = bus.publisher(POSE_KEY, PoseSample)
            ping = session.declare_publisher(PING_KEY, encoding=ENCODING)
            if not poses.wait_matched(timeout=5.0):
                raise BusError("the robot's pose subscriber never matched")
            time.sleep(0.2)  # let the setpoint and pong subscriptions reach the child
            pad = bytes(ping_bytes - STAMP.size)

            def put_pose(t: float) -> None:
                payload = encode(tracker_sample(t))
                put[t] = now()
                poses.put_raw(payload)  # put() is a type check, encode and put_raw

            def put_ping(t: float) -> None:
                payload = STAMP.pack(t) + pad
                raw_put[t] = now()
                ping.put(payload)

            t_start = now()
            sent = _stream(rate_hz, seconds, [(0.0, put_pose), (0.5, put_ping)])
            time.sleep(0.2)
            pong_sub.undeclare()
            ping.undeclare()
        out, err = child.communicate("done\n", timeout=servo_seconds + 60.0)
        if child.returncode != 0 or not out.strip():
            raise BusError(f"the robot process failed ({child.returncode}): {err[-2000:]}")
    finally:
        bus.close()  # idempotent
        if child.poll() is None:
            child.kill()
            child.wait(timeout=5.0)
    summary = json.loads(out.strip().splitlines()[-1])
    keep = t_start + WARMUP if seconds > 3 * WARMUP else -math.inf
    columns: dict[str, list[float]] = {name: [] for name in ROWS}
    for stamp, t_in, t_estimated, t_solved, t_put in summary["stages"]:
        if stamp < keep or stamp not in back:
            continue
        t_back = back[stamp]
        columns[RT_BUS].append(t_back - stamp)
        columns[RT_LAYER].append(t_back - stamp - (t_solved - t_in))
        columns[SEND_BUS].append(put[stamp] - stamp)
        columns[OUT_BUS].append(t_in - put[stamp])
        columns[STAGE_ESTIMATE].append(t_estimated - t_in)
        columns[STAGE_IK].append(t_solved - t_estimated)
        columns[REPLY_BUS].append(t_put - t_solved)
        columns[BACK_BUS].append(t_back - t_put)
    for stamp, t_in, t_put in summary["raw"]:
        if stamp < keep or stamp not in raw_back:
            continue
        columns[RT_RAW].append(raw_back[stamp] - stamp)
        columns[SEND_RAW].append(raw_put[stamp] - stamp)
        columns[OUT_RAW].append(t_in - raw_put[stamp])
        columns[REPLY_RAW].append(t_put - t_in)
        columns[BACK_RAW].append(raw_back[stamp] - t_put)
    rows = [Row(name, _array(columns[name], name)) for name in ROWS]
    lost = (sent - len(back), sent - len(raw_back))
    overlaps = _overlaps(back, raw_back)
    return BusBenchReport(
        rows,
        np.asarray(summary["jitter"], dtype=float),
        rate_hz,
        seconds,
        (ping_bytes, pong_bytes),
        sent,
        lost,
        overlaps,
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="the robot side of `cellctl bench bus`")
    parser.add_argument("--role", choices=["robot"], required=True)
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--servo-seconds", type=float, default=3.0, help="[s] of the servo loop")
    parser.add_argument("--pong-bytes", type=int, required=True, help="[B] of each raw answer")
    args = parser.parse_args(argv)
    return robot_main(args.port, args.servo_seconds, args.pong_bytes)


if __name__ == "__main__":
    sys.exit(main())
