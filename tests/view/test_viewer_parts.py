"""The viewer's parts without a browser: the arm's joint frames against FK, the solids sized
from the DH table, the ink in the palette frame, the replay's recording and playhead, the
panels' text, the CLI's mesh endpoints, and a real server whose scene follows the bus."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tests.ports import free_port_block
from tests.view import fake_cell

from cellctl.bus.config import BusConfig
from cellctl.cell.config import load_cell
from cellctl.cli import build_parser
from cellctl.cli.view import mesh_endpoints
from cellctl.geometry import rot_z, transform
from cellctl.robots import Arm, load_arm
from cellctl.view import DeviceRow, start_replay, start_viewer
from cellctl.view._arm_model import arm_solids, joint_frames, link_offsets
from cellctl.view._ink import InkTrace, pose_at, segments, tips_in_palette
from cellctl.view._panels import status_table
from cellctl.view._recorded import Playhead, Recording

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def arm() -> Arm:
    return load_arm("crs-a255")


joints = st.lists(st.floats(-3.0, 3.0), min_size=5, max_size=5).map(np.array)


@settings(max_examples=50, deadline=None)
@given(q=joints)
def test_the_last_joint_frame_is_the_tool_pose_of_fk(q: np.ndarray) -> None:
    arm = load_arm("crs-a255")
    frames = joint_frames(arm.description, q)
    assert len(frames) == 5
    np.testing.assert_allclose(frames[-1], arm.fk(q), atol=1e-12)


def test_the_solids_are_sized_from_the_dh_table(arm: Arm) -> None:
    offsets = link_offsets(arm.description)
    np.testing.assert_allclose(
        [np.linalg.norm(o) for o in offsets], [0.254, 0, 0.254, 0.254, 0.0508]
    )
    links = [s for s in arm_solids(arm.description) if s.role == "link"]
    assert [round(s.length, 4) for s in links] == [0.254, 0.254, 0.254, 0.0508]
    for solid in links:  # each link's axis runs from its frame's origin to the next one's
        w, x, y, z = solid.wxyz
        axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
        np.testing.assert_allclose(2 * np.asarray(solid.position), solid.length * axis, atol=1e-9)
    column = next(s for s in arm_solids(arm.description) if s.role == "column")
    assert (column.radius, column.length) == (0.075, 0.20)


def test_the_ink_is_the_measured_tip_in_the_palette_frame(arm: Arm) -> None:
    q = np.array([[0.1, -1.0, 1.7, -0.7, 0.0], [0.2, -1.0, 1.7, -0.7, 0.0]])
    X_BP = np.array([transform(rot_z(0.3), [0.35, 0.02, 0.05])] * 2)
    tips = tips_in_palette(arm, q, X_BP)
    for k in range(2):
        p_B = arm.fk(q[k])[:3, 3]
        np.testing.assert_allclose(X_BP[k, :3, :3] @ tips[k] + X_BP[k, :3, 3], p_B, atol=1e-12)
    X0, X1 = transform(np.eye(3), [0, 0, 0]), transform(rot_z(0.2), [1.0, 0, 0])
    middle = pose_at(0.5, [0.0, 1.0], [X0, X1])
    assert middle is not None
    np.testing.assert_allclose(middle, transform(rot_z(0.1), [0.5, 0, 0]), atol=1e-12)


def test_ink_segments_join_only_flagged_points() -> None:
    ink = InkTrace()
    points = np.arange(12.0).reshape(4, 3)
    ink.append(np.arange(4.0), points, np.array([False, True, False, True]))
    lines = segments(ink.points, ink.joined)
    np.testing.assert_array_equal(lines, [[points[0], points[1]], [points[2], points[3]]])
    for _ in range(300):  # grows past its first capacity
        ink.append(np.zeros(10), np.zeros((10, 3)), np.ones(10, dtype=bool))
    assert len(ink) == 3004
    ink.truncate(2)
    assert (len(ink), ink.resets) == (2, 1)


def test_a_recording_replays_with_its_ink_and_error(tmp_path: Path, arm: Arm) -> None:
    path = fake_cell.write_recording(tmp_path / "fake.mcap", seconds=2.0)
    recording = Recording(path, arm, fake_cell.X_BW)
    assert recording.cell == fake_cell.CELL
    assert recording.duration == pytest.approx(2.0, abs=0.01)
    assert recording.truth
    assert len(recording.ink_t) == 500  # every joints sample at 250 Hz, the pen down
    np.testing.assert_allclose(recording.error_mm, 0.1, atol=1e-6)
    assert recording.ink_joined[1:].all() and not recording.ink_joined[0]


def test_the_playhead_plays_seeks_and_stops_at_the_end() -> None:
    head = Playhead(2.0, playing=False)
    assert head.advance(10.0) == 0.0
    head.toggle()
    assert head.advance(10.5) == pytest.approx(0.5)
    head.set_speed(2.0)
    assert head.advance(11.0) == pytest.approx(1.5)
    assert head.advance(12.0) == 2.0 and not head.playing
    head.seek(-1.0)
    assert head.t == 0.0
    head.seek(1.0)
    assert head.toggle() and head.t == 1.0


def test_the_status_table_says_alive_rate_and_age() -> None:
    assert "no device" in status_table([])
    text = status_table(
        [DeviceRow("robot", True, 1000.0, 0.004), DeviceRow("tracker", False, None, 12.5)]
    )
    assert "| robot | **up** | 1000 Hz | 4 ms ago |" in text
    assert "| tracker | **DOWN** | — | 12.5 s ago |" in text


def test_a_rig_that_sent_its_summary_and_exited_is_done_not_down() -> None:
    """Before: a rig that finished its campaign read **DOWN**, as a crashed one does."""
    rows = [DeviceRow("pendulum", False, None, 3.0, True), DeviceRow("juggler", False, None, 3.0)]
    text = status_table(rows)
    assert "| pendulum | done |" in text
    assert "| juggler | **DOWN** |" in text


def test_the_live_cell_marks_a_rig_finished_by_its_summary() -> None:
    from cellctl.bus import Bus
    from cellctl.bus.messages import RigEvent
    from cellctl.view._live import LiveCell

    with Bus(BusConfig.listener(free_port_block(1))) as bus:
        live = LiveCell(bus, "partstest", load_arm("crs-a255"), None)
        outcome = bus.publisher("cellctl/partstest/pendulum/outcome", RigEvent)
        outcome.put(RigEvent(stamp=1.0, event="trial", detail="{}"))
        time.sleep(0.2)
        assert not [r for r in live.picture(2.0).devices if r.finished]
        outcome.put(RigEvent(stamp=1.5, event="summary", detail="{}"))
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            rows = {r.device: r for r in live.picture(2.0).devices}
            if "pendulum" in rows and rows["pendulum"].finished:
                break
            time.sleep(0.02)
        assert rows["pendulum"].finished


def test_the_cli_joins_every_endpoint_of_the_mesh() -> None:
    cell = load_cell(ROOT / "cells" / "fixtureless.toml").with_port(19500)
    config = mesh_endpoints(cell)
    assert config.connect == tuple(f"tcp/127.0.0.1:{p}" for p in range(19500, 19504))
    assert config.listen == ()
    args = build_parser().parse_args(["view", "--replay", "run.mcap", "--port", "8081"])
    assert (args.replay, args.port) == (Path("run.mcap"), 8081)


@pytest.fixture
def cell() -> Iterator[fake_cell.FakeCell]:
    fake = fake_cell.FakeCell(free_port_block(1))
    yield fake
    fake.close()


def test_a_live_viewer_follows_the_bus_at_its_rate_without_a_browser(
    cell: fake_cell.FakeCell,
) -> None:
    with start_viewer(
        BusConfig.connector(cell.port),
        fake_cell.CELL,
        port=free_port_block(1),
        X_BW=fake_cell.X_BW,
        X_BS=fake_cell.X_BS,
        task=ROOT / "cells" / "tasks" / "ellipse.toml",
    ) as viewer:
        assert viewer.url.startswith("http://localhost:")
        deadline = time.monotonic() + 10.0
        while len(viewer.source.ink) < 100 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)
        stats = viewer.stats(window_s=1.0)
        assert stats.rate_hz >= 30.0, stats
        picture = viewer.source.picture(time.monotonic())
        assert picture.mode == "running"
        assert picture.q is not None and picture.X_BP is not None and picture.X_SR is not None
        # the estimate is published 1 mm off the truth at 25 Hz (the truth moves on meanwhile)
        assert picture.X_BP_estimate is not None
        offset = np.linalg.norm(picture.X_BP_estimate[:3, 3] - picture.X_BP[:3, 3])
        assert 0.0 < offset < 2.5e-3
        assert {row.device for row in picture.devices} == {"plotter", "robot", "tracker"}
        assert all(row.alive for row in picture.devices)
    # closed: the server's port is free again
    assert viewer.stats().clients == 0


def test_a_recording_without_joints_is_refused(tmp_path: Path) -> None:
    from cellctl.errors import CellctlError
    from cellctl.recording import RecordingWriter

    path = tmp_path / "empty.mcap"
    with RecordingWriter(path) as writer:
        writer.write("cellctl/x/robot/note", {"stamp": 1.0, "text": "nothing"})
    with pytest.raises(CellctlError, match="no robot joints nor rig states"):
        start_replay(path, port=free_port_block(1))


def test_view_replay_finds_its_default_cell_from_any_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Before, the default cell was cells/fixtureless.toml relative to where the command ran:
    elsewhere, every file got "cells/fixtureless.toml: cannot read the cell file"."""
    from cellctl.cli import main

    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"")
    monkeypatch.chdir(tmp_path)
    assert main(["view", "--replay", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.mcap: not a readable MCAP recording" in err and "cell file" not in err


def test_every_name_the_package_lists_resolves() -> None:
    from cellctl import view

    assert sorted(view.__all__) == sorted(view._MODULES)
    for name in view.__all__:
        assert getattr(view, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        view.nothing  # noqa: B018
