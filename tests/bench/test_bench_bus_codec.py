"""The codec's fast path (what `cellctl bench bus` measures) against its strict path: for any
payload, the same message or the same MessageError."""

from __future__ import annotations

import json
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from cellctl.bus import (
    JointState,
    Message,
    MessageError,
    PoseSample,
    codec,
    decode,
    encode,
    message_types,
)

KINDS = sorted(message_types())
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
numbers = st.one_of(
    finite,
    st.integers(-(10**20), 10**20),
    st.sampled_from([1e308, -1e308, 0.0, -0.0, -1.0, 1.0, 10**400]),
)
values: st.SearchStrategy[Any] = st.one_of(
    numbers,
    st.booleans(),
    st.none(),
    st.sampled_from(["S", "R", "", " P", "a/b", "x: y", "null", "é—", 'q"uote', "starting"]),
    st.text(max_size=6),
    st.lists(numbers, max_size=6),
    st.lists(st.one_of(numbers, st.booleans(), st.text(max_size=2)), max_size=4),
    st.dictionaries(st.text(max_size=3), numbers, max_size=2),
)


EXAMPLES: dict[str, dict[str, Any]] = {  # a valid message of each kind, as wire fields
    "pose": {
        "stamp": 12.5,
        "position": [0.1, -0.2, 0.3],
        "quaternion": [0.0, 0.6, 0.0, 0.8],
        "parent": "S",
        "child": "R",
    },
    "joint_state": {"stamp": 1.0, "q": [0.1, 0.2], "tau": [1.0, 2.0], "q_ref": [], "v_ref": []},
    "status": {"stamp": 3.0, "alive": True, "rate_hz": 120.0},
    "estop": {"stamp": 4.0, "reason": "operator: stop"},
    "task_point": {"stamp": 5.0, "p_P": [0.01, 0.02, 0.0], "pen_down": False},
    "robot_mode": {"stamp": 6.0, "mode": "holding", "reason": "tracker stale"},
    "command": {"stamp": 7.0, "action": "start", "source": "test"},
    "rig_state": {"stamp": 8.0, "names": "t,x", "values": [1.0, 0.5]},
    "rig_event": {"stamp": 9.0, "event": "summary", "detail": '{"catch_rate": 1.0}'},
    "task_source": {"stamp": 10.0, "name": "line", "toml": "units = 'mm'", "svg": ""},
    "motion_choice": {"stamp": 11.0, "name": "arc", "motion": '{"kind": "arc"}'},
    "notice": {"stamp": 12.0, "text": "sent", "refused": False, "task": "line"},
}


def _like(value: Any) -> st.SearchStrategy[Any]:
    """Values of the same JSON type as `value` (valid or not for its field)."""
    if isinstance(value, bool):
        return st.booleans()
    if isinstance(value, float):
        return numbers
    if isinstance(value, str):
        return st.one_of(st.sampled_from(["S", "R", "running", "stop"]), st.text(max_size=4))
    return st.lists(numbers, min_size=max(0, len(value) - 1), max_size=len(value) + 1)


@st.composite
def payloads(draw: st.DrawFn) -> tuple[str, bytes]:
    """A JSON object near a valid message of some kind: a few of its fields changed to values
    of the same or another type, dropped or repeated, an unknown one added, spacing varied; or
    bytes that are not UTF-8 JSON."""
    kind = draw(st.sampled_from(KINDS))
    example = EXAMPLES.get(kind) or dict.fromkeys(message_types()[kind].field_names(), 0.0)
    pairs = []
    for name, valid in example.items():
        change = draw(st.integers(0, 15))
        if change == 0:
            continue  # dropped
        value = draw(values) if change == 1 else draw(_like(valid)) if change <= 3 else valid
        pairs.append((name, value))
    if draw(st.integers(0, 7)) == 0 and pairs:
        pairs.append(draw(st.sampled_from(pairs)))  # a duplicate key
    if draw(st.integers(0, 7)) == 0:
        pairs.append((draw(st.sampled_from(["X", "kind", "stamp "])), draw(values)))
    if draw(st.booleans()):
        pairs = draw(st.permutations(pairs))
    sep = draw(st.sampled_from([(",", ":"), (", ", ": "), (" ,", " :"), ("\n,", ":\t")]))
    body = sep[0].join(f"{json.dumps(n)}{sep[1]}{json.dumps(v)}" for n, v in pairs)
    text = "{" + body + "}"
    mangle = draw(st.integers(0, 15))
    if mangle == 0:
        text = text[: draw(st.integers(0, len(text)))]
    elif mangle == 1:
        text = f"[{text}]"
    elif mangle == 2:
        text = text.replace("1.0", "NaN").replace("0.0", "-Infinity")
    elif mangle == 3:
        text = text.replace("0.1", "1e400")
    data = text.encode()
    if mangle == 4:
        data = data.replace(b"S", b"\xff")
    return kind, data


def _outcome(fn: Any, kind: str, data: bytes) -> tuple[str, Any]:
    try:
        message = fn(message_types()[kind], data)
    except MessageError as error:
        return "error", str(error)
    except (TypeError, ValueError, OverflowError) as error:  # what the constructor lets out
        return "raised", type(error).__name__
    fields = {n: (getattr(message, n), type(getattr(message, n))) for n in message.field_names()}
    return "message", (type(message), fields, message)


@settings(max_examples=3000, deadline=None)
@given(payloads())
def test_fast_and_strict_paths_agree(case: tuple[str, bytes]) -> None:
    kind, data = case
    assert _outcome(decode, kind, data) == _outcome(codec._decode, kind, data)


@settings(max_examples=500, deadline=None)
@given(
    stamp=st.floats(0.0, 1e9),
    q=st.lists(finite, min_size=1, max_size=6),
    reason=st.text(max_size=8),
)
def test_encoding_round_trips_through_both_paths(stamp: float, q: list[float], reason: str) -> None:
    message = JointState(stamp=stamp, q=tuple(q), q_ref=tuple(q))
    payload = encode(message)
    assert decode(JointState, payload) == message == codec._decode(JointState, payload)
    assert json.loads(payload) == json.loads(codec._encode_strict(message))


def test_a_valid_pose_takes_the_fast_path_and_a_colon_in_a_string_does_not_break_it() -> None:
    pose = PoseSample(
        stamp=1.5, position=(0.1, 0.2, 0.3), quaternion=(0.0, 0.0, 0.0, 1.0), parent="S", child="R"
    )
    schema = codec._build_schema(PoseSample)
    assert schema is not None
    assert codec._fast_decode(PoseSample, schema, encode(pose)) == pose
    assert decode(PoseSample, encode(pose)) == pose
    duplicate = (
        b'{"stamp":1,"stamp":2,"position":[0,0,0],"quaternion":[0,0,0,1],"parent":"S","child":"R"}'
    )
    assert codec._fast_decode(PoseSample, schema, duplicate) is None


def test_every_message_kind_has_a_fast_schema() -> None:
    for kind, cls in message_types().items():
        assert issubclass(cls, Message)
        assert codec._build_schema(cls) is not None, kind
