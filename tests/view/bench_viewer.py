"""What the viewer costs and how fast it is: the figures of docs/viewer.md.

    python tests/view/bench_viewer.py jitter [--seconds 15] [--rendering ...]  # ± a browser
    python tests/view/bench_viewer.py paired --seconds 900 [--slice 2]  # the same, interleaved
    python tests/view/bench_viewer.py cell
    python tests/view/bench_viewer.py ready [--runs 5] [--view-wait 3 0] [--rendering ...]
    python tests/view/bench_viewer.py page [--runs 5] [--rendering ...]
    python tests/view/bench_viewer.py meshes [--runs 5] [--triangles 0 20000 100000]
    python tests/view/bench_viewer.py screenshot runs/fixtureless-calibrated.mcap

`jitter`: a fake cell (`fake_cell`, the real streams at their rates) in its own process; a
servo probe in another — the 1 kHz loop of `cellctl bench bus` (`ArmLoop.tick` each period,
its period error measured) — runs `--seconds` in each of three conditions: no viewer; the
viewer attached (its own process, as `cellctl view` runs); the viewer with a headless chromium
showing the page. It prints p50/p99/max of |period error| and the p99 ratios.

`paired`: the same probe, viewer and browser, measured in slices of `--slice` seconds taking
turns within one run of the probe: the viewer's process and the browser's running; the
browser's frozen (SIGSTOP: no CPU, nothing drawn); both frozen. The machine's own disturbances,
which last a fraction of a second and decide a 15 s round's p99 in any condition, then fall
on all conditions alike. It prints p50/p99/max of |period error| in each condition, the p99
ratios, and how far each moves when the slices are drawn again with replacement (a bootstrap
over slices): a p99 near 1 % of disturbed periods swings between ~0 and tens of µs.

`cell`: the real cell (`cellctl run cells/fixtureless.toml --headless`, its own processes),
with the viewer attached and a headless chromium: the page's ready time (from the viewer's
start to the arm's pixels on the canvas), the scene updates per second while the cell draws.

`ready`: the target's measure, from `cellctl run cells/fixtureless.toml --view` starting to
its page served, loaded, its E-STOP shown and the arm drawn (median and max over `--runs`), in
a freshly started browser and in one that has shown another WebGL page before. The page times
the last two by its own clock (`browser.PageClock`).

`page`: the page alone, the same command idle in its wait for a page before the page is opened:
the E-STOP and the arm after navigation, and how long the page took to create its WebGL context.

`--rendering` (ready, page, jitter): the browser's ways of running without a GPU
(`browser.RENDERING`), each in turn, run by run: "software" (the default; a browser on a
machine without a GPU) and "swiftshader-as-gpu" (Chromium's test-bot mode, what the tests used
until it had a name).

`meshes`: what a robot file's meshes cost the page, against the arm drawn from its solids.

`screenshot`: docs/img/viewer.png, a recording replayed and paused 7 s into the drawing.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from selenium.webdriver.common.by import By

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from tests.ports import free_port_block  # noqa: E402
from tests.view import browser  # noqa: E402

from cellctl.bench.bus import servo_period_errors  # noqa: E402
from cellctl.view import start_viewer  # noqa: E402
from cellctl.view._panels import ESTOP_LABEL  # noqa: E402

NOTICE_CLOSE = ".mantine-Notification-root button"
# The servo probe: when each period of a 1 kHz loop began, after a line "start" once it runs.
PROBE = """
import json, sys
from cellctl.bench.bus import servo_period_starts
from cellctl.robots import load_arm
from cellctl.devices.runner import PRIORITY, loop_priority
loop_priority("servo probe", PRIORITY)  # as a device's loop runs
arm = load_arm("crs-a255")
print("start", flush=True)
print(json.dumps(servo_period_starts(arm, float(sys.argv[1])).tolist()))
"""
FAKE = """
import sys, time
sys.path.insert(0, sys.argv[2])
from tests.view.fake_cell import FakeCell
cell = FakeCell(int(sys.argv[1]))
print("up", flush=True)
sys.stdin.readline()
cell.close()
"""
VIEWER = """
import sys, time
from cellctl.bus.config import BusConfig
from cellctl.view import start_viewer
sys.path.insert(0, sys.argv[3])
from tests.view import fake_cell
v = start_viewer(BusConfig.connector(int(sys.argv[1])), fake_cell.CELL, port=int(sys.argv[2]),
                 X_BW=fake_cell.X_BW, X_BS=fake_cell.X_BS)
print(v.url, flush=True)
sys.stdin.readline()
s = v.stats(window_s=5.0)
print(f"{s.updates / s.seconds:.1f} {s.rate_hz:.1f}", flush=True)
v.close()
"""


def _probe(seconds: float) -> list[float]:
    """|period error| [µs] of each period of the servo probe, run `seconds`."""
    out = subprocess.run(
        [sys.executable, "-c", PROBE, str(seconds)], capture_output=True, text=True, check=True
    )
    return [float(e) for e in _period_errors_us(_period_starts(out.stdout))]


def _period_starts(probe_output: str) -> np.ndarray:
    """The probe's printed period starts [s]."""
    return np.asarray(json.loads(probe_output.strip().splitlines()[-1]))


def _period_errors_us(starts: np.ndarray) -> np.ndarray:
    """|period error| [µs] of each period, from its start times."""
    return np.abs(servo_period_errors(starts)) * 1e6


def _started(args: list[str]) -> tuple[subprocess.Popen[str], str]:
    process = subprocess.Popen(
        [sys.executable, "-c", *args], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert process.stdout is not None
    line = process.stdout.readline().strip()
    while line and not (line == "up" or line.startswith("http")):
        line = process.stdout.readline().strip()
    return process, line


def _finish(process: subprocess.Popen[str]) -> str:
    out, _ = process.communicate("done\n", timeout=30)
    return out.strip()


NONE, VIEWER_ONLY = "no viewer", "viewer, no browser"


def _show_viewer(driver: Any, url: str) -> None:
    """The viewer's page opened, once it shows the arm."""
    driver.get(url.replace("localhost", "127.0.0.1"))
    browser.wait_for(lambda: browser.arm_pixels(driver) > browser.ARM_PIXELS, 60, "the arm")


def _with_browser(rendering: str) -> str:
    return f"viewer + chromium, {rendering}"


def jitter(seconds: float, rounds: int, renderings: list[str]) -> None:
    """Each round: the viewer alone, then with the browser in each of `renderings`, then no
    viewer; pooled, and per round. A round that catches one of the machine's disturbances
    (hundreds of µs in any condition) decides a pooled p99, so the median of the rounds' p99s
    is printed beside it."""
    bus_port = free_port_block(1)
    cell, _ = _started([FAKE, str(bus_port), str(ROOT)])
    names = [VIEWER_ONLY, *(_with_browser(r) for r in renderings), NONE]
    errors: dict[str, list[float]] = {name: [] for name in names}
    p99s: dict[str, list[float]] = {name: [] for name in names}
    rates: list[str] = []

    def measure(name: str) -> None:
        e = _probe(seconds)
        errors[name] += e
        p99s[name].append(float(np.percentile(e, 99)))

    try:
        time.sleep(1.0)
        for _ in range(rounds):
            viewer, url = _started([VIEWER, str(bus_port), str(free_port_block(1)), str(ROOT)])
            try:
                time.sleep(1.0)
                measure(VIEWER_ONLY)
                for rendering in renderings:
                    with browser.chromium(rendering) as driver:
                        _show_viewer(driver, url)
                        measure(_with_browser(rendering))
                rates.append(_finish(viewer).splitlines()[0])
            finally:
                if viewer.poll() is None:
                    viewer.kill()
            measure(NONE)
    finally:
        _finish(cell)
    for name, e in errors.items():
        a = np.asarray(e)
        rounds_p99 = " ".join(f"{p:.0f}" for p in p99s[name])
        print(
            f"{name:36s} |period error| p50 {np.percentile(a, 50):5.1f} µs  "
            f"p99 {np.percentile(a, 99):7.1f} µs  max {a.max():8.1f} µs  "
            f"({len(a)} periods; p99 per round {rounds_p99})"
        )
    pooled = {name: float(np.percentile(e, 99)) for name, e in errors.items()}
    median = {name: float(np.median(p)) for name, p in p99s.items()}
    for name in names[:-1]:
        print(
            f"p99 ratio, {name} / no viewer: pooled {pooled[name] / pooled[NONE]:.2f}, "
            f"median of the rounds' {median[name] / max(median[NONE], 1.0):.2f}"
        )
    print(f"scene updates per second (whole run, last 5 s) per round: {'; '.join(rates)}")


RUNNING, BROWSER_FROZEN, FROZEN = "viewer + browser", "viewer, browser frozen", "both frozen"


def _descendants(pid: int) -> list[int]:
    """`pid` and every process below it, from /proc."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # it ended meanwhile
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = [], [pid]
    while todo:
        found.append(todo.pop())
        todo += children.get(found[-1], [])
    return found


def jitter_paired(seconds: float, slice_s: float, rendering: str) -> None:
    """One probe run of `seconds`, in slices of `slice_s` taking turns: the viewer and a browser
    showing its page running, the browser frozen, both frozen; each period counted in the
    slice it ended in."""
    import os
    import signal

    bus_port = free_port_block(1)
    cell, _ = _started([FAKE, str(bus_port), str(ROOT)])
    viewer, url = _started([VIEWER, str(bus_port), str(free_port_block(1)), str(ROOT)])
    slices: list[tuple[float, str]] = []  # (start [s, perf_counter], condition)
    try:
        with browser.chromium(rendering) as driver:
            _show_viewer(driver, url)
            browser_pids = _descendants(driver.service.process.pid)
            frozen = {
                RUNNING: [],
                BROWSER_FROZEN: browser_pids,
                FROZEN: [viewer.pid, *browser_pids],
            }
            probe = subprocess.Popen(
                [sys.executable, "-c", PROBE, str(seconds)],
                stdout=subprocess.PIPE,
                text=True,
            )
            assert probe.stdout is not None
            probe.stdout.readline()  # "start"
            began = time.perf_counter()
            try:
                for k in range(int(seconds / slice_s) + 1):
                    condition = (RUNNING, BROWSER_FROZEN, FROZEN)[k % 3]
                    for pid in frozen[FROZEN]:
                        with contextlib.suppress(ProcessLookupError):
                            stop = pid in frozen[condition]
                            os.kill(pid, signal.SIGSTOP if stop else signal.SIGCONT)
                    slices.append((time.perf_counter(), condition))
                    time.sleep(max(0.0, began + (k + 1) * slice_s - time.perf_counter()))
                    if probe.poll() is not None:
                        break
                out, _ = probe.communicate(timeout=seconds + 30)
            finally:
                for pid in frozen[FROZEN]:
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(pid, signal.SIGCONT)
            alive = browser.arm_pixels(driver) > browser.ARM_PIXELS
        rate = _finish(viewer).splitlines()[0]
    finally:
        if viewer.poll() is None:
            viewer.kill()
        _finish(cell)
    starts = _period_starts(out)
    errors = _period_errors_us(starts)
    which = np.searchsorted([t for t, _ in slices], starts[1:], side="right") - 1
    print(
        f"{len(slices)} slices of {slice_s:g} s, browser rendering {rendering}; the page "
        f"{'still' if alive else 'no longer'} showed the arm after; viewer updates per second "
        f"(whole run, last 5 s): {rate}"
    )
    rng = np.random.default_rng(0)
    by_slice = {
        condition: [errors[which == i] for i, (_, c) in enumerate(slices) if c == condition]
        for condition in (RUNNING, BROWSER_FROZEN, FROZEN)
    }
    by_slice = {c: [e for e in chunks if len(e)] for c, chunks in by_slice.items()}

    def resampled_p99(chunks: list[np.ndarray]) -> np.ndarray:
        """p99 of the condition's periods, its slices drawn again with replacement, 400 times."""
        picks = rng.integers(0, len(chunks), size=(400, len(chunks)))
        return np.array([np.percentile(np.concatenate([chunks[i] for i in p]), 99) for p in picks])

    resampled = {c: resampled_p99(chunks) for c, chunks in by_slice.items()}
    for condition, chunks in by_slice.items():
        e = np.concatenate(chunks)
        low, high = np.percentile(resampled[condition], [5, 95])
        print(
            f"{condition:24s} |period error| p50 {np.percentile(e, 50):4.1f} µs  p99 "
            f"{np.percentile(e, 99):6.1f} µs (90 % of resamples {low:.1f}–{high:.1f})  max "
            f"{e.max():7.1f} µs  ({len(chunks)} slices, {len(e)} periods; over 20 / 50 / 200 µs: "
            f"{np.mean(e > 20) * 100:.2f} / {np.mean(e > 50) * 100:.2f} / "
            f"{np.mean(e > 200) * 100:.2f} %)"
        )
    base = np.concatenate(by_slice[FROZEN])
    for condition in (RUNNING, BROWSER_FROZEN):
        ratio = np.percentile(np.concatenate(by_slice[condition]), 99) / max(
            np.percentile(base, 99), 1.0
        )
        spread = resampled[condition] / np.maximum(resampled[FROZEN], 1.0)
        low, high = np.percentile(spread, [5, 95])
        print(
            f"p99 ratio, {condition} / {FROZEN}: {ratio:.2f} (90 % of resamples {low:.2f}–"
            f"{high:.2f}; a p99 under 1 µs counted as 1 µs)"
        )


def cell_run(screenshot: Path | None) -> None:
    from cellctl.bus.messages import RobotMode
    from cellctl.bus.session import Bus
    from cellctl.cell.config import load_cell
    from cellctl.cli.view import mesh_endpoints

    cell = load_cell(ROOT / "cells" / "fixtureless.toml").with_port(free_port_block(4))
    run = subprocess.Popen(
        [sys.executable, "-m", "cellctl", "run", str(cell.path), "--headless", "--no-progress",
         "--no-compare-uncorrected", "--port", str(cell.bus.port), "--run-dir", "/tmp/viewbench"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    modes: list[RobotMode] = []
    try:
        with Bus(mesh_endpoints(cell)) as bus, browser.chromium() as driver:
            bus.subscribe(f"cellctl/{cell.name}/robot/mode", RobotMode, modes.append)
            browser.wait_for(lambda: modes and modes[-1].mode == "running", 60, "the cell")
            clock = browser.PageClock(driver, ESTOP_LABEL)
            started = time.time()  # the page's clock is the epoch's
            viewer = start_viewer(
                mesh_endpoints(cell),
                cell.name,
                port=free_port_block(1),
                X_BW=cell.X_BW,
                X_BS=cell.X_BS,
                task=cell.task,
            )
            with viewer:
                served = time.time() - started
                driver.get(viewer.url)
                loaded = time.time() - started
                marks = clock.ready(60)
                interactive, ready = (marks[name] - started for name in ("button", "arm"))
                clock.close()
                browser.wait_for(lambda: len(viewer.source.ink) > 500, 60, "2 s of ink")
                rate = viewer.stats(window_s=2.0)
                if screenshot is not None:  # without the "software WebGL" notice
                    for close in driver.find_elements(By.CSS_SELECTOR, NOTICE_CLOSE):
                        close.click()
                    browser.tab(driver, "Tip error").click()
                    driver.save_screenshot(str(screenshot))
                picture = viewer.source.picture(time.monotonic())
        print(
            f"server up {served:.2f} s after start_viewer, page loaded {loaded:.2f} s, its E-STOP "
            f"shown {interactive:.2f} s, the arm's pixels on the canvas {ready:.2f} s (the page's "
            "clock); the cell drawing meanwhile"
        )
        print(f"scene updates {rate.rate_hz:.1f} per second over 2 s while the cell draws")
        error = f"{picture.error_mm[-1]:.3f} mm" if len(picture.error_mm) else "—"
        print(f"mode {picture.mode}; tip error now {error}")
    finally:
        run.wait(timeout=120)


def page_ready(runs: int, waits: list[float], renderings: list[str]) -> None:
    """The target's own measure, `runs` times in each of two browsers: from `cellctl run
    cells/fixtureless.toml --view` starting to the page served, loaded, its E-STOP shown and
    the arm's pixels on the canvas. Each run has a headless chromium of its own, idle on
    about:blank when the command starts: "fresh", just started; "warmed", having shown another
    site's WebGL page first (a plain one, no viser), as an operator's running browser has. The
    command starts the cell once the page has drawn itself, or after --view-wait without a
    page; each of `waits` is run in turn, run by run (0: the cell starts at once), and in each
    of the browser's `renderings`.

    The page times its E-STOP and its arm by its own clock (`browser.PageClock`): a WebDriver
    poll waits behind the page's scripts, and a screenshot poll takes the page's CPU."""
    stages = ("served", "loaded", "E-STOP shown", "arm drawn")
    kinds = [
        (rendering, wait, kind)
        for rendering in renderings
        for wait in waits
        for kind in ("fresh", "warmed")
    ]
    times: dict[tuple[str, float, str], list[list[float]]] = {key: [] for key in kinds}
    for _ in range(runs):
        for rendering, wait, browser_kind in kinds:
            with browser.chromium(rendering) as driver:
                if browser_kind == "warmed":
                    _show_another_webgl_page(driver)
                row = _page_ready_once(driver, wait)
            times[rendering, wait, browser_kind].append(row)
            named = "  ".join(f"{name} {t:.2f}" for name, t in zip(stages, row, strict=True))
            print(f"{rendering:<18} --view-wait {wait:g} {browser_kind:<7} {named} s")
    for (rendering, wait, browser_kind), rows in times.items():
        columns = np.array(rows).T
        print(
            f"{rendering}, {browser_kind} browser, --view-wait {wait:g}, {runs} runs, after the "
            "command started:"
        )
        for name, column in zip(stages, columns, strict=True):
            print(f"  {name:<13} median {np.median(column):5.2f} s  max {column.max():5.2f} s")


# A page of another site that draws with WebGL: one orange triangle, no viser (so no script of
# the viewer's is in the browser's caches).
_WEBGL_PAGE = """<canvas id=c width=600 height=400></canvas><script>
const gl = document.getElementById('c').getContext('webgl');
const shader = (kind, text) => {
  const s = gl.createShader(kind); gl.shaderSource(s, text); gl.compileShader(s); return s;
};
const program = gl.createProgram();
gl.attachShader(program, shader(gl.VERTEX_SHADER,
  'attribute vec2 p; void main() { gl_Position = vec4(p, 0.0, 1.0); }'));
gl.attachShader(program, shader(gl.FRAGMENT_SHADER,
  'precision mediump float; void main() { gl_FragColor = vec4(0.91, 0.46, 0.1, 1.0); }'));
gl.linkProgram(program); gl.useProgram(program);
gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
gl.bufferData(gl.ARRAY_BUFFER, new Float32Array([-1, -1, 1, -1, 0, 1]), gl.STATIC_DRAW);
gl.enableVertexAttribArray(0); gl.vertexAttribPointer(0, 2, gl.FLOAT, false, 0, 0);
gl.drawArrays(gl.TRIANGLES, 0, 3);
</script>"""


def _show_another_webgl_page(driver: Any) -> None:
    import base64

    driver.get("data:text/html;base64," + base64.b64encode(_WEBGL_PAGE.encode()).decode())
    browser.wait_for(lambda: browser.arm_pixels(driver) > 500, 60, "the other page")


def _page_ready_once(driver: Any, wait: float) -> list[float]:
    """[s] after the command started: served, loaded, E-STOP shown and arm drawn (the last two
    by the page's clock)."""
    driver.get("about:blank")
    with browser.PageClock(driver, ESTOP_LABEL) as clock:
        started = time.time()  # the page's clock is the epoch's
        run, url = _run_with_view(wait)
        try:
            browser.wait_for(lambda: browser.answers(url), 30, "the viewer's server", poll=0.01)
            served = time.time() - started
            driver.get(url)
            loaded = time.time() - started
            marks = clock.ready(60)
            browser.button(driver, ESTOP_LABEL)  # what the page marked is there
            assert browser.arm_pixels(driver) > browser.ARM_PIXELS, "the arm marked, not shown"
        finally:
            run.terminate()
            run.wait(timeout=60)
    return [served, loaded, *(marks[name] - started for name in ("button", "arm"))]


def _run_with_view(wait: float) -> tuple[subprocess.Popen[bytes], str]:
    """`cellctl run cells/fixtureless.toml --view` started, and the URL of its page."""
    from cellctl.cell.config import load_cell

    cell = load_cell(ROOT / "cells" / "fixtureless.toml")
    port, view_port = free_port_block(len(cell.devices) + 1), free_port_block(1)
    run = subprocess.Popen(
        [sys.executable, "-m", "cellctl", "run", str(cell.path), "--view", "--view-port",
         str(view_port), "--port", str(port), "--no-progress", "--duration", "15",
         "--no-compare-uncorrected", "--run-dir", "/tmp/viewbench", "--view-wait", str(wait)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    return run, f"http://127.0.0.1:{view_port}/"


# Times each WebGL context the page creates (viser's is the one that takes long in software).
_CONTEXT_TIMES = """
window.__contextMs = [];
const getContext = HTMLCanvasElement.prototype.getContext;
HTMLCanvasElement.prototype.getContext = function (kind, attributes) {
  const t = performance.now();
  const context = getContext.call(this, kind, attributes);
  if (String(kind).startsWith('webgl')) window.__contextMs.push(performance.now() - t);
  return context;
};
"""


def page_alone(runs: int, renderings: list[str]) -> None:
    """The page's own time, with nothing of the command's beside it: `cellctl run … --view`
    started and idle in its wait for a first page (--view-wait 60), then, 3 s later, the page
    opened in a browser that has shown another site's WebGL page. Its E-STOP and its arm by the
    page's clock after navigation, and how long creating its WebGL contexts took; in each of the
    browser's `renderings` in turn, run by run."""
    rows: dict[str, list[list[float]]] = {rendering: [] for rendering in renderings}
    for _ in range(runs):
        for rendering, done in rows.items():
            with browser.chromium(rendering) as driver:
                _show_another_webgl_page(driver)
                done.append(_page_alone_once(driver))
            print(
                f"{rendering:<18} after navigation: E-STOP {done[-1][0]:.2f} s, arm "
                f"{done[-1][1]:.2f} s; the slowest WebGL context took {done[-1][2]:.2f} s"
            )
    for rendering, done in rows.items():
        medians = np.median(np.array(done), axis=0)
        print(
            f"the page alone, {rendering}, {runs} runs, medians: E-STOP {medians[0]:.2f} s, arm "
            f"{medians[1]:.2f} s after navigation; its WebGL context {medians[2]:.2f} s"
        )


def _page_alone_once(driver: Any) -> list[float]:
    """[s] after navigation: E-STOP shown, arm drawn; the slowest WebGL context's creation."""
    driver.get("about:blank")
    run, url = _run_with_view(60.0)
    try:
        browser.wait_for(lambda: browser.answers(url), 30, "the viewer's server", poll=0.01)
        time.sleep(3.0)  # the command idle in its wait
        timer = driver.execute_cdp_cmd(
            "Page.addScriptToEvaluateOnNewDocument", {"source": _CONTEXT_TIMES}
        )
        with browser.PageClock(driver, ESTOP_LABEL) as clock:
            navigated = time.time()
            driver.get(url)
            marks = clock.ready(60)
        contexts = driver.execute_script("return window.__contextMs") or [0.0]
        driver.execute_cdp_cmd(
            "Page.removeScriptToEvaluateOnNewDocument", {"identifier": timer["identifier"]}
        )
    finally:
        run.terminate()
        run.wait(timeout=60)
    return [marks["button"] - navigated, marks["arm"] - navigated, max(contexts) / 1e3]


def mesh_cost(runs: int, sizes: list[int]) -> None:
    """What meshes cost the page: a live viewer on a fake cell drawing the arm from its solids
    (0) or from a robot file whose five links each name a sphere of about `size` triangles,
    the sizes alternating run by run, each page in a browser of its own that has shown another
    site's WebGL page. Prints start_viewer's time and the E-STOP and the arm after navigation."""
    import tempfile

    from tests.view import fake_cell
    from tests.view.meshes import robot_with_meshes

    from cellctl.bus.config import BusConfig

    rows: dict[int, list[list[float]]] = {size: [] for size in sizes}
    cell = fake_cell.FakeCell(free_port_block(1))
    try:
        with tempfile.TemporaryDirectory() as folder:
            robots = {
                size: robot_with_meshes(Path(folder) / str(size), triangles=size) if size else None
                for size in sizes
            }
            for _ in range(runs):
                for size, robot in robots.items():
                    started = time.perf_counter()
                    viewer = start_viewer(
                        BusConfig.connector(cell.port),
                        fake_cell.CELL,
                        port=free_port_block(1),
                        robot=robot or "crs-a255",
                        X_BW=fake_cell.X_BW,
                        X_BS=fake_cell.X_BS,
                    )
                    up = time.perf_counter() - started
                    try:
                        with browser.chromium() as driver:
                            _show_another_webgl_page(driver)
                            with browser.PageClock(driver, ESTOP_LABEL) as clock:
                                navigated = time.time()
                                driver.get(viewer.url)
                                marks = clock.ready(120)
                    finally:
                        viewer.close()
                    row = [up, marks["button"] - navigated, marks["arm"] - navigated]
                    rows[size].append(row)
                    print(
                        f"{size:>7} triangles a link: start_viewer {row[0]:.2f} s, after "
                        f"navigation E-STOP {row[1]:.2f} s, arm {row[2]:.2f} s"
                    )
    finally:
        cell.close()
    for size, values in rows.items():
        up, button, arm = np.median(np.array(values), axis=0)
        what = f"{size} triangles a link" if size else "the solids"
        print(
            f"{what}, {runs} runs, medians: start_viewer {up:.2f} s, E-STOP {button:.2f} s, "
            f"arm {arm:.2f} s after navigation"
        )


def screenshot(recording: Path, out: Path, seconds_drawn: float = 7.0) -> None:
    """The docs' picture: a replay, paused `seconds_drawn` into the drawing, Tip error tab."""
    from cellctl.cell.config import load_cell
    from cellctl.view import start_replay

    cell = load_cell(ROOT / "cells" / "fixtureless.toml")
    with browser.chromium() as driver:
        viewer = start_replay(
            recording,
            port=free_port_block(1),
            X_BW=cell.X_BW,
            X_BS=cell.X_BS,
            task=cell.task,
            playing=False,
        )
        with viewer:
            run = viewer.source.recording  # type: ignore[attr-defined]
            viewer.source.playhead.seek(run.ink_t[0] - run.start + seconds_drawn)  # type: ignore[attr-defined]
            driver.set_window_size(1280, 800)
            driver.get(viewer.url)
            browser.wait_for(lambda: browser.arm_pixels(driver) > browser.ARM_PIXELS, 60, "arm")
            for close in driver.find_elements(By.CSS_SELECTOR, NOTICE_CLOSE):
                close.click()
            browser.tab(driver, "Tip error").click()
            time.sleep(3.0)
            driver.save_screenshot(str(out))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "what", choices=("jitter", "paired", "cell", "ready", "page", "meshes", "screenshot")
    )
    parser.add_argument("recording", type=Path, nargs="?", help="screenshot: the MCAP file")
    parser.add_argument(
        "--seconds", type=float, default=8.0, help="[s] jitter: per condition, round; paired: all"
    )
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--slice", type=float, default=2.0, help="paired: [s] per slice")
    parser.add_argument("--runs", type=int, default=5, help="ready, page: runs of the cell")
    parser.add_argument(
        "--view-wait", type=float, nargs="+", default=[3.0], help="ready: [s] each, in turn"
    )
    parser.add_argument(
        "--triangles", type=int, nargs="+", default=[0, 20_000, 100_000], help="meshes: per link"
    )
    parser.add_argument(
        "--rendering",
        nargs="+",
        choices=tuple(browser.RENDERING),
        default=["software"],
        help="ready, page, jitter: the browser's rendering, each in turn",
    )
    parser.add_argument("--screenshot", type=Path, default=None)
    args = parser.parse_args()
    if args.what == "jitter":
        jitter(args.seconds, args.rounds, args.rendering)
    elif args.what == "paired":
        jitter_paired(args.seconds, args.slice, args.rendering[0])
    elif args.what == "ready":
        page_ready(args.runs, args.view_wait, args.rendering)
    elif args.what == "page":
        page_alone(args.runs, args.rendering)
    elif args.what == "meshes":
        mesh_cost(args.runs, args.triangles)
    elif args.what == "screenshot":
        screenshot(args.recording, args.screenshot or ROOT / "docs" / "img" / "viewer.png")
    else:
        cell_run(args.screenshot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
