"""Messages and codec: round trips, and every malformed payload refused by key and field."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cellctl.bus import (
    Command,
    EStop,
    JointState,
    Message,
    MessageError,
    PoseSample,
    Status,
    decode,
    encode,
    message_type,
    message_types,
)
from cellctl.bus.codec import MAX_PAYLOAD_BYTES
from cellctl.errors import CellctlError

KEY = "cellctl/seed/fastrak/pose"
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
stamps = st.floats(min_value=0.0, max_value=1e9, allow_nan=False)


def pose(**overrides: object) -> dict[str, object]:
    fields: dict[str, object] = {
        "stamp": 12.5,
        "position": [0.1, -0.2, 0.3],
        "quaternion": [0.0, 0.0, 0.0, 1.0],
        "parent": "S",
        "child": "R",
    }
    fields.update(overrides)
    return fields


def payload(fields: dict[str, object]) -> bytes:
    return json.dumps(fields).encode()


def test_registry_holds_every_kind() -> None:
    kinds = message_types()
    assert kinds["joint_state"] is JointState
    assert kinds["pose"] is PoseSample
    assert kinds["status"] is Status
    assert kinds["estop"] is EStop
    assert {"task_point", "robot_mode", "command"} <= set(kinds)
    assert message_type("pose") is PoseSample
    with pytest.raises(
        MessageError, match="unknown message kind; known: command, estop, joint_state"
    ):
        message_type("twist")


def test_a_kind_registers_once() -> None:
    with pytest.raises(TypeError, match="'pose' is already PoseSample"):

        @dataclass(frozen=True)
        class OtherPose(Message, kind="pose"):
            x: float


def test_message_error_is_a_cellctl_error() -> None:
    assert issubclass(MessageError, CellctlError)


@given(
    stamp=stamps,
    q=st.lists(finite, min_size=1, max_size=8),
    with_refs=st.booleans(),
)
def test_joint_state_round_trips(stamp: float, q: list[float], with_refs: bool) -> None:
    n = len(q)
    refs = tuple(float(i) for i in range(n)) if with_refs else ()
    message = JointState(stamp=stamp, q=tuple(q), tau=refs, q_ref=refs, v_ref=refs)
    assert decode(JointState, encode(message)) == message


@given(
    stamp=stamps,
    position=st.tuples(finite, finite, finite),
    axis=st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(lambda v: sum(c * c for c in v) > 1e-3),
)
def test_pose_round_trips(
    stamp: float, position: tuple[float, float, float], axis: tuple[float, ...]
) -> None:
    norm = math.sqrt(sum(c * c for c in axis))
    x, y, z, w = (c / norm for c in axis)
    message = PoseSample(
        stamp=stamp, position=position, quaternion=(x, y, z, w), parent="S", child="R"
    )
    assert decode("pose", encode(message), key=KEY) == message


def test_status_and_estop_round_trip() -> None:
    for message in (Status(stamp=1.0, alive=True, rate_hz=120.0), EStop(stamp=2.0, reason="op")):
        assert decode(type(message), encode(message)) == message


def test_numbers_are_normalised_and_sequences_frozen() -> None:
    message = JointState(stamp=1, q=np.array([1.0, 2.0]).tolist(), tau=(np.float32(0.5), 3))  # type: ignore[arg-type]
    assert message.q == (1.0, 2.0)
    assert message.tau == (0.5, 3.0)
    assert all(type(v) is float for v in (message.stamp, *message.q, *message.tau))


@pytest.mark.parametrize(
    ("data", "field", "reason"),
    [
        (b"not json", "<payload>", "is not JSON"),
        (b"\xff\xfe{}", "<payload>", "is not UTF-8"),
        (b"[1, 2, 3]", "<payload>", "is not a JSON object"),
        (payload(pose(quaternion=[0.0, 0.0, 0.0, 2.0])), "quaternion", "has norm 2, not 1"),
        (payload(pose(quaternion=[0.0, 0.0, 1.0])), "quaternion", "has 3 numbers, needs 4"),
        (payload(pose(position=[0.1, 0.2])), "position", "has 2 numbers, needs 3"),
        (payload(pose(position=["x", 0.2, 0.3])), "position[0]", "is not a number"),
        (payload(pose(position=[True, 0.2, 0.3])), "position[0]", "is not a number"),
        (payload(pose(position="0 0 0")), "position", "is not a list of numbers"),
        (
            b'{"stamp": NaN, "position": [0,0,0], "quaternion": [0,0,0,1], "parent": "S", '
            b'"child": "R"}',
            "stamp",
            "is not finite",
        ),
        (payload(pose(stamp=1e400)), "stamp", "is not finite"),
        (payload(pose(stamp=-1.0)), "stamp", "is negative"),
        (payload(pose(stamp="12.5")), "stamp", "is not a number"),
        (payload(pose(parent="")), "parent", "is not a frame name"),
        (payload(pose(child=7)), "child", "is not a string"),
        (payload({k: v for k, v in pose().items() if k != "child"}), "child", "is missing"),
        (payload(pose(X=[[1.0]])), "X", "is not a field of pose; fields: stamp, position"),
        (b'{"stamp": 1, "stamp": 2}', "stamp", "appears more than once"),
    ],
)
def test_malformed_pose_is_refused_naming_key_and_field(
    data: bytes, field: str, reason: str
) -> None:
    with pytest.raises(MessageError) as caught:
        decode(PoseSample, data, key=KEY)
    error = caught.value
    assert (error.key, error.kind, error.field) == (KEY, "pose", field)
    assert reason in error.reason
    assert str(error).startswith(f"{KEY}: pose.{field}")


@pytest.mark.parametrize(
    ("fields", "field"),
    [
        ({"stamp": 1.0, "q": []}, "q"),
        ({"stamp": 1.0, "q": [0.1, 0.2], "tau": [1.0]}, "tau"),
        ({"stamp": 1.0, "q": [0.1, 0.2], "v_ref": [1.0, 2.0, 3.0]}, "v_ref"),
        ({"stamp": 1.0, "q": [0.1, math.inf]}, "q[1]"),
    ],
)
def test_malformed_joint_state_is_refused(fields: dict[str, object], field: str) -> None:
    data = json.dumps(fields).encode()  # json writes inf as Infinity, which Python parses
    with pytest.raises(MessageError) as caught:
        decode(JointState, data, key="cellctl/seed/arm/joints")
    assert caught.value.field == field


def test_status_and_estop_checks() -> None:
    with pytest.raises(MessageError, match=r"status.alive = 1: is not a bool"):
        decode(Status, b'{"stamp": 1, "alive": 1, "rate_hz": 10}')
    with pytest.raises(MessageError, match=r"status.rate_hz = -1.0: is negative"):
        Status(stamp=1.0, alive=True, rate_hz=-1.0)
    with pytest.raises(MessageError, match=r"estop.reason: is empty"):
        EStop(stamp=1.0, reason="  ")


def test_bad_messages_cannot_be_built_or_encoded() -> None:
    with pytest.raises(MessageError, match=r"<local>: pose.quaternion"):
        PoseSample(stamp=0.0, position=(0, 0, 0), quaternion=(1, 1, 0, 0), parent="S", child="R")
    with pytest.raises(MessageError, match="is not a cellctl message"):
        encode({"stamp": 1.0})  # type: ignore[arg-type]


def test_quaternion_tolerance_admits_float32_rounding() -> None:
    q = np.array([0.1, 0.2, 0.3, 0.9], dtype=np.float32)
    q /= np.linalg.norm(q)
    x, y, z, w = (float(c) for c in q)
    PoseSample(stamp=0.0, position=(0, 0, 0), quaternion=(x, y, z, w), parent="S", child="R")


def test_oversized_payload_is_refused_before_parsing() -> None:
    with pytest.raises(MessageError, match=r"pose.<payload>: is \d+ bytes, more than"):
        decode(PoseSample, b" " * (MAX_PAYLOAD_BYTES + 1), key=KEY)


def test_a_speed_command_carries_a_rate_within_its_range() -> None:
    assert Command(stamp=0.0, action="speed", value=0.5).value == 0.5
    with pytest.raises(MessageError, match="speed must be within"):
        Command(stamp=0.0, action="speed", value=1.5)
    assert Command(stamp=0.0, action="stop").value == 1.0  # unused by the other actions
