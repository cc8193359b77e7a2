"""The viewer in a real headless browser: the page shows the arm (pixels, not the DOM), its
e-stop stops the robot as the bus sees it, the replay scrubber moves the arm, and the
operator's choices clicked in the page (a task, an upload, a palette program) go out on the bus.

The live tests run against `fake_cell.FakeCell` (the robot's, plotter's and tracker's streams
at their rates, an e-stop handled as the robot does) on a loopback bus; the viewer joins it
as the CLI does, one more peer connecting to it."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys
from selenium.webdriver.remote.webdriver import WebDriver
from tests.ports import free_port_block, listening_bus
from tests.view import browser, fake_cell
from tests.view.browser import arm_mask, arm_pixels, canvas_rgb, page_text, wait_for
from tests.view.meshes import robot_with_meshes

from cellctl.bus.config import BusConfig
from cellctl.bus.messages import (
    SPEED_RANGE,
    Command,
    EStop,
    JointState,
    MotionChoice,
    RobotMode,
    TaskSource,
)
from cellctl.view import Viewer, start_replay, start_viewer
from cellctl.view._panels import ESTOP_LABEL

TASKS = Path(__file__).resolve().parents[2] / "cells" / "tasks"
READY_BOUND_S = 30.0  # [s] the test's bound on page ready on a busy machine; target 3 s (docs)
WAIT_S = 15.0  # [s] for anything else the page or the bus should show


@pytest.fixture(scope="module")
def driver() -> Iterator[WebDriver]:
    with browser.chromium() as d:
        yield d


@pytest.fixture
def cell() -> Iterator[fake_cell.FakeCell]:
    fake = fake_cell.FakeCell(free_port_block(1))
    yield fake
    fake.close()


def _viewer_on(cell: fake_cell.FakeCell, draw_arm: bool = True) -> Viewer:
    """A live viewer joining the fake cell, as the CLI's does."""
    return start_viewer(
        BusConfig.connector(cell.port),
        fake_cell.CELL,
        port=free_port_block(1),
        X_BW=fake_cell.X_BW,
        X_BS=fake_cell.X_BS,
        draw_arm=draw_arm,
    )


@pytest.fixture
def live(cell: fake_cell.FakeCell) -> Iterator[Viewer]:
    viewer = _viewer_on(cell)
    yield viewer
    viewer.close()


def test_the_page_shows_the_arm_moving_with_its_ink_and_status(
    driver: WebDriver, cell: fake_cell.FakeCell
) -> None:
    started = time.monotonic()
    viewer = _viewer_on(cell)
    try:
        driver.get(viewer.url)
        wait_for(lambda: arm_pixels(driver) > browser.ARM_PIXELS, READY_BOUND_S, "the arm")
        ready = time.monotonic() - started
        print(f"page ready {ready:.2f} s after start_viewer")  # docs/viewer.md
        first = arm_mask(canvas_rgb(driver))
        wait_for(
            lambda: (arm_mask(canvas_rgb(driver)) ^ first).sum() > 300, WAIT_S, "the arm to move"
        )
        text = wait_for(lambda: "robot" in (t := page_text(driver)) and t, WAIT_S, "the status")
        assert "running" in text
        for device in ("plotter", "robot", "tracker"):
            assert device in text
        stats = viewer.stats(window_s=2.0)
        print(f"{stats.rate_hz:.1f} scene updates/s with the browser attached")
        assert stats.clients == 1
        # ≥ 30/s is held without a browser (test_viewer_parts); here a software-rendering
        # chromium shares the two cores, and the viewer's thread, not prioritised, gives way
        assert stats.rate_hz >= 15.0, stats
        # the ink: every pen-down sample's tip in P, 0.1 mm from the fake task point
        assert len(viewer.source.ink) > 50
        picture = viewer.source.picture(time.monotonic())
        assert picture.error_truth
        np.testing.assert_allclose(picture.error_mm, 1e3 * fake_cell.ERROR_M, atol=2e-3)
    finally:
        viewer.close()


def test_a_robot_file_with_meshes_is_drawn_by_its_meshes(
    driver: WebDriver, cell: fake_cell.FakeCell, tmp_path: Path
) -> None:
    """Every body of this robot file names a box mesh, so only the meshes (the links' colour)
    can put the arm's orange on the canvas; their solids are left out."""
    viewer = start_viewer(
        BusConfig.connector(cell.port),
        fake_cell.CELL,
        port=free_port_block(1),
        robot=robot_with_meshes(tmp_path),
        X_BW=fake_cell.X_BW,
        X_BS=fake_cell.X_BS,
    )
    try:
        driver.get(viewer.url)
        wait_for(lambda: arm_pixels(driver) > browser.ARM_PIXELS, READY_BOUND_S, "the meshes")
        first = arm_mask(canvas_rgb(driver))
        wait_for(
            lambda: (arm_mask(canvas_rgb(driver)) ^ first).sum() > 300, WAIT_S, "the meshes to move"
        )
    finally:
        viewer.close()


def test_the_page_clock_marks_the_estop_and_the_arm_as_the_screenshots_see_them(
    driver: WebDriver, cell: fake_cell.FakeCell
) -> None:
    """The page-ready bench times the page by its own clock (`browser.PageClock`): its marks
    come no later than a poll from here sees the same, and no arm is marked on a page without
    one."""
    for draw_arm in (True, False):
        viewer = _viewer_on(cell, draw_arm)
        try:
            with browser.PageClock(driver, ESTOP_LABEL) as clock:
                driver.get(viewer.url)
                browser.button(driver, ESTOP_LABEL)
                seen = time.time()
                marks = wait_for(lambda: "button" in (m := clock.times()) and m, 1.0, "the mark")
                # The frame that paints the button may wait behind one of the page's long
                # script tasks (0.1–0.6 s each while it starts); a WebDriver poll was 0.3–0.8 s
                # late. A fresh-check saw the frame 0.22 s after the DOM had the button.
                assert marks["button"] <= seen + 0.6
                if draw_arm:
                    wait_for(lambda: arm_pixels(driver) > browser.ARM_PIXELS, READY_BOUND_S, "arm")
                    seen = time.time()
                    marks = wait_for(lambda: "arm" in (m := clock.times()) and m, 1.0, "the mark")
                    assert marks["button"] <= marks["arm"] <= seen  # looked for from the button on
                else:
                    time.sleep(3.0)  # the scene is up, and drawn many times over
                    assert arm_pixels(driver) < browser.ARM_PIXELS  # (the software-GL notice's bar)
                    assert "arm" not in clock.times()
        finally:
            viewer.close()


def test_the_pages_estop_stops_the_robot_as_seen_on_the_bus(
    driver: WebDriver, cell: fake_cell.FakeCell, live: Viewer
) -> None:
    # The bus as the robot sees it: the fake cell's own session (Zenoh peers do not route for
    # each other, so a third peer would not hear the viewer).
    estops: list[EStop] = []
    modes: list[RobotMode] = []
    joints: list[JointState] = []
    bus = cell.bus
    bus.subscribe(f"cellctl/{fake_cell.CELL}/*/estop", EStop, estops.append)
    bus.subscribe(f"cellctl/{fake_cell.CELL}/robot/mode", RobotMode, modes.append)
    bus.subscribe(f"cellctl/{fake_cell.CELL}/robot/joints", JointState, joints.append)
    driver.get(live.url)
    wait_for(lambda: arm_pixels(driver) > browser.ARM_PIXELS, READY_BOUND_S, "the arm")
    wait_for(lambda: modes and modes[-1].mode == "running", WAIT_S, "the robot running")
    pressed = time.monotonic()
    browser.button(driver, "E-STOP").click()
    wait_for(lambda: estops, WAIT_S, "an EStop on the bus")
    print(f"EStop on the bus {1e3 * (time.monotonic() - pressed):.0f} ms after the click")
    assert estops[0].reason.startswith("e-stop pressed in the viewer")
    # the fake robot's own subscription is another callback: it may come a moment later
    wait_for(lambda: cell.estops, WAIT_S, "the fake robot's EStop")
    assert cell.estops[0].reason == estops[0].reason
    wait_for(lambda: modes[-1].mode == "holding", WAIT_S, "the robot holding")
    n = len(joints)
    wait_for(lambda: len(joints) > n + 20, WAIT_S, "more joint samples")
    assert len({j.q for j in joints[n:]}) == 1  # at rest
    wait_for(lambda: "holding" in page_text(driver), WAIT_S, "the page showing 'holding'")
    picture = live.source.picture(time.monotonic())
    assert picture.mode == "holding"


def test_moving_the_replay_scrubber_moves_the_arm(driver: WebDriver, tmp_path: Path) -> None:
    recording = fake_cell.write_recording(tmp_path / "fake.mcap", seconds=4.0)
    viewer = start_replay(
        recording,
        port=free_port_block(1),
        X_BW=fake_cell.X_BW,
        X_BS=fake_cell.X_BS,
        playing=False,
    )
    try:
        driver.get(viewer.url)
        browser.tab(driver, "Replay").click()
        wait_for(lambda: arm_pixels(driver) > browser.ARM_PIXELS, READY_BOUND_S, "the arm")
        time.sleep(0.5)  # the scene's fade-in settles
        before = arm_mask(canvas_rgb(driver))
        assert viewer.source.shown_t == 0.0
        track = driver.find_element(By.CSS_SELECTOR, ".mantine-Slider-root")
        width = track.size["width"]
        ActionChains(driver).move_to_element_with_offset(track, int(0.25 * width), 0).click(
        ).perform()  # fmt: skip
        wait_for(lambda: viewer.source.shown_t > 2.0, WAIT_S, "the playhead to follow the scrubber")
        # 3 s into the fake run the waist is at −0.5 rad (its sweep's trough), from 0 at 0 s
        changed = wait_for(
            lambda: int((arm_mask(canvas_rgb(driver)) ^ before).sum()) > 500,
            WAIT_S,
            "the arm to move",
        )
        assert changed
        assert 2.5 < viewer.source.shown_t < 3.5
    finally:
        viewer.close()


def test_the_operators_choices_clicked_in_the_page_go_out_on_the_bus(
    driver: WebDriver, tmp_path: Path
) -> None:
    """The Control tab as an operator uses it: pause and resume, the task speed two steps down
    from the keyboard, a task picked and sent, a
    palette program picked and sent, an SVG uploaded; a file that is no drawing is refused on
    the page."""
    with listening_bus() as (bus, port):
        commands: list[Command] = []
        bus.subscribe(f"cellctl/{fake_cell.CELL}/*/command", Command, commands.append)
        tasks: list[TaskSource] = []
        motions: list[MotionChoice] = []
        bus.subscribe(f"cellctl/{fake_cell.CELL}/*/task_choice", TaskSource, tasks.append)
        bus.subscribe(f"cellctl/{fake_cell.CELL}/*/motion_choice", MotionChoice, motions.append)
        with start_viewer(
            BusConfig.connector(port),
            fake_cell.CELL,
            port=free_port_block(1),
            task=TASKS / "ellipse.toml",
            tasks={"ellipse": TASKS / "ellipse.toml", "logo": TASKS / "logo.toml"},
            motions={"arc": {"kind": "arc"}, "still": {"kind": "still"}},
        ) as viewer:
            driver.get(viewer.url)
            browser.tab(driver, "Control").click()
            for action in ("Pause", "Resume"):
                browser.button(driver, action).click()
            wait_for(lambda: len(commands) == 2, WAIT_S, "the two commands on the bus")
            assert [c.action for c in commands] == ["pause", "resume"]
            slider = browser.find(driver, "//*[@role='slider']")  # task speed, at its top
            # focused, not clicked: a click lands somewhere on the thumb and may move it
            driver.execute_script("arguments[0].focus()", slider)
            assert float(slider.get_attribute("aria-valuenow")) == SPEED_RANGE[1]
            for _ in range(2):
                slider.send_keys(Keys.ARROW_LEFT)
            wait_for(
                lambda: float(slider.get_attribute("aria-valuenow")) < SPEED_RANGE[1] - 0.09,
                WAIT_S,
                "the slider two steps down",
            )
            two_steps_down = pytest.approx(SPEED_RANGE[1] - 0.1)  # the slider's step is 0.05
            wait_for(
                lambda: commands[-1].action == "speed" and commands[-1].value == two_steps_down,
                WAIT_S,
                "the task speed on the bus",
            )
            browser.choose(driver, "task", "logo")
            browser.button(driver, "Draw this task next").click()
            wait_for(lambda: tasks, WAIT_S, "the chosen task on the bus")
            assert tasks[0].name == "logo" and tasks[0].source.startswith("viewer (client ")
            assert "<svg" in tasks[0].svg  # the task file's own SVG goes with it
            browser.choose(driver, "palette motion", "still")
            browser.button(driver, "Move the palette so").click()
            wait_for(lambda: motions, WAIT_S, "the chosen program on the bus")
            assert motions[0].name == "still" and motions[0].motion == '{"kind": "still"}'
            browser.upload(driver, TASKS / "logo.svg")
            wait_for(lambda: len(tasks) == 2, WAIT_S, "the uploaded task on the bus")
            assert "upload logo.svg" in tasks[1].source and "<svg" in tasks[1].svg
            empty = tmp_path / "empty.svg"
            empty.write_text('<svg xmlns="http://www.w3.org/2000/svg"></svg>')
            browser.upload(driver, empty)
            wait_for(lambda: "refused" in page_text(driver), WAIT_S, "the page refusing it")
            assert "empty.svg" in page_text(driver)
            time.sleep(0.5)
            assert len(tasks) == 2  # nothing more went out
