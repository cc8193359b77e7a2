"""The bus between real processes on tcp/127.0.0.1, multicast and gossip scouting off.

The test process listens on a free loopback port; each device process connects to it with an
empty listen list. Every wait has a timeout; every process started is reaped at teardown.
"""

from __future__ import annotations

import itertools
import logging
import signal
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import pytest
from tests.ports import listening_bus

from cellctl.bus import (
    Bus,
    BusConfig,
    BusError,
    Health,
    MessageError,
    PoseSample,
    Status,
    StreamWatchdog,
    WatchdogMonitor,
    key,
    now,
)

CELL = "bustest"
RATE = 120.0  # [Hz] the Fastrak's rate with one receiver
PERIOD = 1.0 / RATE  # [s]
START_TIMEOUT = 10.0  # [s] for a device process to come up
SOURCE = "cellctl.bus.examples.pose_source"


@pytest.fixture
def hub() -> Iterator[tuple[Bus, int]]:
    """The test's own session, listening on a free loopback port."""
    with listening_bus() as hub:
        yield hub


@pytest.fixture
def spawn() -> Iterator[list[subprocess.Popen[str]]]:
    """Processes started by a test; any still running at teardown are killed and reaped."""
    started: list[subprocess.Popen[str]] = []
    yield started
    for process in started:
        if process.poll() is None:
            process.kill()
        process.wait(timeout=5.0)


def start_source(
    started: list[subprocess.Popen[str]], port: int, device: str
) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", SOURCE, "--connect", f"tcp/127.0.0.1:{port}"]
    command += ["--cell", CELL, "--device", device, "--rate", str(RATE), "--duration", "20"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    started.append(process)
    return process


def wait_until(predicate: object, timeout: float, what: str) -> None:
    assert callable(predicate)
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.002)


def test_poses_arrive_in_order_with_low_latency(
    hub: tuple[Bus, int], spawn: list[subprocess.Popen[str]], capsys: pytest.CaptureFixture[str]
) -> None:
    bus, port = hub
    arrivals: list[tuple[float, float]] = []  # (stamp, arrival) [s]
    statuses: list[Status] = []
    bus.subscribe(
        key(CELL, "tracker", "pose"), PoseSample, lambda m: arrivals.append((m.stamp, now()))
    )
    bus.subscribe(key(CELL, "tracker", "status"), Status, statuses.append)
    watcher = bus.watch_devices(CELL)
    start_source(spawn, port, "tracker")
    assert watcher.wait("tracker", timeout=START_TIMEOUT), "tracker never came up"
    wanted = int(1.5 * RATE)
    wait_until(lambda: len(arrivals) >= wanted, 5.0, f"{wanted} poses")

    stamps = [s for s, _ in arrivals[:wanted]]
    assert all(b > a for a, b in itertools.pairwise(stamps)), "stamps out of order"
    gaps = [b - a for a, b in itertools.pairwise(stamps)]
    assert statistics.median(gaps) == pytest.approx(PERIOD, rel=0.2)
    latencies = sorted(arrival - stamp for stamp, arrival in arrivals[:wanted])
    p50 = latencies[len(latencies) // 2]
    p99 = latencies[int(0.99 * (len(latencies) - 1))]
    with capsys.disabled():
        print(
            f"\n[bus] one-way latency stamp→callback over {len(latencies)} poses at {RATE:g} Hz: "
            f"p50 {p50 * 1e6:.0f} µs, p99 {p99 * 1e6:.0f} µs, max {latencies[-1] * 1e6:.0f} µs"
        )
    assert latencies[0] >= 0.0
    assert p99 < 0.020, f"p99 latency {p99 * 1e3:.1f} ms: the loopback link is broken"
    wait_until(lambda: bool(statuses), 3.0, "a status heartbeat")
    assert statuses[0].alive


BAD_POSES: list[tuple[bytes, str]] = [  # (payload, the field its rejection must name)
    (b"not json", "<payload>"),
    (b'{"stamp": 1.0}', "position"),
    (
        b'{"stamp": 1.0, "position": [0, 0, 0], "quaternion": [0, 0, 0, 2], '
        b'"parent": "S", "child": "R"}',
        "quaternion",
    ),
    (
        b'{"stamp": NaN, "position": [0, 0, 0], "quaternion": [0, 0, 0, 1], '
        b'"parent": "S", "child": "R"}',
        "stamp",
    ),
    (
        b'{"stamp": 1.0, "position": [0, "x", 0], "quaternion": [0, 0, 0, 1], '
        b'"parent": "S", "child": "R"}',
        "position[1]",
    ),
]

RAW_PUBLISHER = """
import sys
from cellctl.bus import Bus, BusConfig, PoseSample, key
BAD = {bad!r}
with Bus(BusConfig.connector({port})) as bus:
    publisher = bus.publisher(key({cell!r}, "liar", "pose"), PoseSample)
    if not publisher.wait_matched(timeout=5.0):
        sys.exit("no subscriber matched")
    for payload in BAD:
        publisher.put_raw(payload)
    publisher.put(PoseSample(stamp=2.0, position=(0, 0, 0), quaternion=(0, 0, 0, 1),
                             parent="S", child="R"))
"""


def test_malformed_payloads_are_rejected_and_never_delivered(
    hub: tuple[Bus, int], caplog: pytest.LogCaptureFixture
) -> None:
    bus, port = hub
    topic = key(CELL, "liar", "pose")
    delivered: list[PoseSample] = []
    rejections: list[MessageError] = []
    caplog.set_level(logging.WARNING, logger="cellctl.bus")
    subscription = bus.subscribe(topic, PoseSample, delivered.append, rejections.append)
    script = RAW_PUBLISHER.format(bad=[p for p, _ in BAD_POSES], port=port, cell=CELL)
    result = subprocess.run(
        [sys.executable, "-c", script], check=False, capture_output=True, text=True, timeout=15.0
    )
    assert result.returncode == 0, result.stderr
    wait_until(lambda: bool(delivered), 3.0, "the one valid pose")

    assert [m.stamp for m in delivered] == [2.0]
    assert subscription.rejected == len(BAD_POSES)
    assert subscription.received == 1
    assert [(e.key, e.field) for e in rejections] == [(topic, f) for _, f in BAD_POSES]
    logged = [r.getMessage() for r in caplog.records if r.name == "cellctl.bus"]
    assert any(f"{topic}: pose.quaternion" in line for line in logged), logged


def test_killed_device_is_seen_down_and_its_stream_stale(
    hub: tuple[Bus, int], spawn: list[subprocess.Popen[str]]
) -> None:
    bus, port = hub
    watchdog = StreamWatchdog("victim/pose", PERIOD, n_periods=3)
    bus.subscribe(key(CELL, "victim", "pose"), PoseSample, lambda m: watchdog.feed(m.stamp))
    watcher = bus.watch_devices(CELL)
    process = start_source(spawn, port, "victim")
    assert watcher.wait("victim", timeout=START_TIMEOUT), "victim never came up"
    wait_until(lambda: watchdog.samples >= 30, 3.0, "30 poses")

    stale_at: list[tuple[float, Health]] = []
    went_stale = threading.Event()

    def on_stale(_dog: StreamWatchdog, health: Health) -> None:
        stale_at.append((now(), health))
        went_stale.set()

    with WatchdogMonitor([watchdog], on_stale=on_stale) as monitor:
        time.sleep(0.1)
        assert not went_stale.is_set(), f"stale while streaming: {stale_at}"
        killed = now()
        process.send_signal(signal.SIGKILL)
        assert process.wait(timeout=5.0) == -signal.SIGKILL
        assert watcher.wait("victim", up=False, timeout=2.0), "victim not seen down in 2 s"
        assert went_stale.wait(timeout=2.0), "stream never reported stale"
    down_after = watcher.events[-1].at - killed
    stale_after = stale_at[0][0] - killed
    margin = 0.1  # [s] scheduling slack on a loaded machine
    assert stale_after <= monitor.bound(watchdog) + margin, stale_at
    # Whichever criterion crosses first: the stamp age leads the arrival age by the latency.
    reason = stale_at[0][1].reason
    assert reason.startswith(("no sample arrived", "newest stamp is")), reason
    print(f"down after {down_after * 1e3:.1f} ms, stale after {stale_after * 1e3:.1f} ms")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signalled_device_exits_cleanly_and_withdraws_its_token(
    hub: tuple[Bus, int], spawn: list[subprocess.Popen[str]], signum: signal.Signals
) -> None:
    bus, port = hub
    device = f"calm-{signum.name.lower()}"
    watcher = bus.watch_devices(CELL)
    process = start_source(spawn, port, device)
    assert watcher.wait(device, timeout=START_TIMEOUT), f"{device} never came up"
    process.send_signal(signum)
    _out, err = process.communicate(timeout=5.0)
    assert process.returncode == 0, err
    assert "withdrawing the token" in err
    assert watcher.wait(device, up=False, timeout=2.0), f"{device} token still present"
    assert device not in watcher.alive()


def test_a_publisher_is_matched_only_once_a_subscriber_is(hub: tuple[Bus, int]) -> None:
    """Before: `matched` was the truth of zenoh's MatchingStatus object, always true, so
    `wait_matched` (replay's `--wait`, the bus bench) never waited."""
    bus, port = hub
    topic = key(CELL, "matching", "pose")
    with Bus(BusConfig.connector(port)) as other:
        publisher = other.publisher(topic, PoseSample)
        assert not publisher.matched
        assert not publisher.wait_matched(timeout=0.2)
        bus.subscribe(topic, PoseSample, lambda _m: None)
        assert publisher.wait_matched(timeout=5.0)
        assert publisher.matched


def test_closed_bus_refuses_use(hub: tuple[Bus, int]) -> None:
    _bus, port = hub
    with Bus(BusConfig.connector(port)) as other:
        publisher = other.publisher(key(CELL, "late", "pose"), PoseSample)
    assert other.closed
    other.close()  # idempotent
    with pytest.raises(BusError, match="closed"):
        other.publisher(key(CELL, "late", "pose"), PoseSample)
    with pytest.raises(BusError, match=r"cellctl/bustest/late/pose: put failed"):
        publisher.put_raw(b"{}")


def test_keys_and_kinds_are_checked_at_the_bus(hub: tuple[Bus, int]) -> None:
    bus, _port = hub
    with pytest.raises(BusError, match="must be concrete"):
        bus.publisher(f"cellctl/{CELL}/*/pose", PoseSample)
    with pytest.raises(BusError, match="not a valid Zenoh key expression"):
        bus.subscribe("cellctl//pose", PoseSample, print)
    publisher = bus.publisher(key(CELL, "mixed", "pose"), PoseSample)
    with pytest.raises(MessageError, match="publisher takes PoseSample, got Status"):
        publisher.put(Status(stamp=1.0, alive=True, rate_hz=1.0))  # type: ignore[arg-type]
