"""The rigs in the viewer: drawn from their recorded or live `rig_state`, with the arm absent in
a cell of rigs only."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from tests.ports import free_port_block

from cellctl.bus.messages import RigState
from cellctl.recording import RecordingWriter
from cellctl.view import start_replay
from cellctl.view._rigs import rig_kind

JUGGLER_NAMES = (
    "t,pan,tilt,cradle_x,cradle_y,cradle_z,ball_x,ball_y,ball_z,landing_x,landing_y,landing_z,"
    "in_flight"
)
PENDULUM_NAMES = "t,x,theta,controller_index,stabiliser_index"


def _juggler(t: float) -> RigState:
    """The ball thrown straight up from the cradle at 1 m/s² scale: up, then down."""
    z = 0.5 + max(0.0, 4.0 * t - 4.9 * t * t)
    values = (t, 0.0, 0.0, 0.7, 0.0, 0.5, 0.7, 0.0, z, 0.7, 0.0, 0.5, 1.0)
    return RigState(stamp=10.0 + t, names=JUGGLER_NAMES, values=values)


def _pendulum(t: float) -> RigState:
    return RigState(
        stamp=10.0 + t, names=PENDULUM_NAMES, values=(t, 0.1 * t, math.pi * t, 2.0, 1.0)
    )


def _recording(path: Path) -> Path:
    with RecordingWriter(path) as writer:
        for k in range(81):
            t = k / 100
            writer.write_message("cellctl/lab/juggler/rig_state", _juggler(t))
            writer.write_message("cellctl/lab/pendulum/rig_state", _pendulum(t))
    return path


def test_a_rig_is_known_by_the_names_it_publishes() -> None:
    assert rig_kind(dict.fromkeys(JUGGLER_NAMES.split(","), 0.0)) == "juggler"
    assert rig_kind(dict.fromkeys(PENDULUM_NAMES.split(","), 0.0)) == "pendulum"
    assert rig_kind({"t": 0.0, "q": 1.0}) is None


def test_a_recording_of_rigs_only_replays_and_the_scrubber_moves_them(tmp_path: Path) -> None:
    path = _recording(tmp_path / "rigs.mcap")
    with start_replay(path, port=free_port_block(1), draw_arm=False, playing=False) as viewer:
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and (
            len(viewer.scene.rigs.drawn) < 2 or not viewer.panels.rigs.content
        ):
            time.sleep(0.05)
        assert set(viewer.scene.rigs.drawn) == {"juggler", "pendulum"}
        assert viewer.panels.rigs.content.count("**") == 4  # a line per rig
        assert "**pendulum:** stabilising (lqg)" in viewer.panels.rigs.content
        source = viewer.source
        source.playhead.seek(0.4)
        high = source.picture(time.monotonic()).rigs
        source.playhead.seek(0.8)
        later = source.picture(time.monotonic()).rigs
    assert high["juggler"]["ball_z"] == pytest.approx(0.5 + 4.0 * 0.4 - 4.9 * 0.16)
    assert later["juggler"]["ball_z"] < high["juggler"]["ball_z"]
    assert later["pendulum"]["x"] == pytest.approx(0.08)
    np.testing.assert_allclose(later["pendulum"]["theta"], 0.8 * math.pi)
