"""Bus messages in MCAP: every kind round trips, poses are Foxglove FrameTransforms that validate
against its schema, the writer is thread-safe, and a killed recorder leaves a readable file."""

from __future__ import annotations

import json
import logging
import math
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any, NamedTuple

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from cellctl.bus import Message, PoseSample, Status, message_types
from cellctl.errors import ConfigError
from cellctl.recording import (
    FRAME_TRANSFORM,
    KIND_METADATA,
    RecordingWriter,
    message_counts,
    read_bus_messages,
    read_messages,
    topics,
)

# Field values of one valid message per kind; a new kind must add its example here.
EXAMPLES: dict[str, dict[str, Any]] = {
    "joint_state": {"q": (0.1, -0.2, 0.3), "tau": (1.0, 2.0, 3.0), "q_ref": (), "v_ref": ()},
    "pose": {
        "position": (0.4, -0.1, 0.05),
        "quaternion": (0.0, 0.0, math.sin(0.3), math.cos(0.3)),
        "parent": "S",
        "child": "R",
    },
    "status": {"alive": True, "rate_hz": 119.8},
    "estop": {"reason": "test: operator pressed the button"},
    "task_point": {"p_P": (0.01, 0.02, 0.0), "pen_down": True},
    "robot_mode": {"mode": "holding", "reason": "paused by the operator"},
    "command": {"action": "pause", "source": "test"},
    "rig_state": {"names": "t,x,theta", "values": (1.5, 0.02, 3.1)},
    "rig_event": {"event": "throw", "detail": '{"caught": true, "miss_m": 0.004}'},
    "task_source": {
        "name": "logo",
        "toml": '[[stroke]]\ntype = "svg"\nfile = "logo.svg"\n',
        "svg": "<svg/>",
        "svg_file": "logo.svg",
        "source": "viewer (client 0)",
    },
    "motion_choice": {"name": "still", "motion": '{"kind": "still"}', "source": "test"},
    "notice": {"text": "task 'logo' refused before motion", "refused": True, "task": "logo"},
}


def example(kind: str, stamp: float) -> Message:
    return message_types()[kind](stamp=stamp, **EXAMPLES[kind])


def examples(stamp: float) -> list[tuple[str, Message]]:
    """(topic, message) for every registered kind at `stamp`."""
    return [
        (f"cellctl/rec/{kind.replace('_', '-')}/stream", example(kind, stamp))
        for kind in sorted(message_types())
    ]


# ---- a small JSON-schema validator (jsonschema is not installed in the venv) ---------------

_TYPES: dict[str, Any] = {
    "object": dict,
    "array": list,
    "string": str,
    "boolean": bool,
    "number": (int, float),
    "integer": int,
}


def schema_errors(value: Any, schema: dict[str, Any], where: str = "$") -> list[str]:
    """What `value` breaks of the keywords type, properties, required, additionalProperties,
    items, minItems, maxItems, minimum and maximum (the ones these schemas use)."""
    kind = schema.get("type")
    if kind is not None:
        ok = isinstance(value, _TYPES[kind])
        if kind in ("number", "integer") and isinstance(value, bool):
            ok = False
        if not ok:
            return [f"{where}: {value!r} is not {kind}"]
    errors: list[str] = []
    if isinstance(value, dict):
        props = schema.get("properties", {})
        errors += [f"{where}: missing {r}" for r in schema.get("required", []) if r not in value]
        if schema.get("additionalProperties") is False:
            errors += [f"{where}: extra {k}" for k in value if k not in props]
        for k, sub in props.items():
            if k in value:
                errors += schema_errors(value[k], sub, f"{where}.{k}")
    if isinstance(value, list):
        if len(value) < schema.get("minItems", 0) or len(value) > schema.get("maxItems", 1 << 30):
            errors.append(f"{where}: {len(value)} items")
        for i, item in enumerate(value):
            errors += schema_errors(item, schema.get("items", {}), f"{where}[{i}]")
    if isinstance(value, int | float) and not isinstance(value, bool):
        if "minimum" in schema and value < schema["minimum"]:
            errors.append(f"{where}: {value} < {schema['minimum']}")
        if "maximum" in schema and value > schema["maximum"]:
            errors.append(f"{where}: {value} > {schema['maximum']}")
    return errors


def test_the_validator_catches_what_foxglove_would_refuse() -> None:
    schema = {
        "type": "object",
        "properties": {"n": {"type": "integer", "minimum": 0}, "v": {"type": "number"}},
        "required": ["n"],
    }
    assert schema_errors({"n": 1, "v": 2.5}, schema) == []
    assert schema_errors({"v": 1.0}, schema) == ["$: missing n"]
    assert schema_errors({"n": 1.5}, schema) == ["$.n: 1.5 is not integer"]
    assert schema_errors({"n": -1}, schema) == ["$.n: -1 < 0"]
    assert schema_errors({"n": True}, schema) == ["$.n: True is not integer"]


# ---- round trips ------------------------------------------------------------------------------


def test_every_message_kind_reads_back_equal(tmp_path: Path) -> None:
    assert set(EXAMPLES) >= set(message_types()), "add an example of the new kind to EXAMPLES"
    path = tmp_path / "all.mcap"
    written = [m for k in range(5) for m in examples(12.0 + 0.001 * k)]
    with RecordingWriter(path) as rec:
        for topic, message in written:
            rec.write_message(topic, message)
    read = list(read_bus_messages(path))
    assert [(r.topic, r.message) for r in read] == written
    assert all(type(r.message) is type(m) for r, (_, m) in zip(read, written, strict=True))
    topic, message = read[0]  # a NamedTuple: unpacks as (topic, message)
    assert (topic, message) == written[0]
    assert message_counts(path) == {t: 5 for t, _ in examples(0.0)}
    only = {written[0][0]}
    assert [r.topic for r in read_bus_messages(path, only)] == [written[0][0]] * 5


def test_a_pose_stamp_survives_to_the_nanosecond(tmp_path: Path) -> None:
    path = tmp_path / "pose.mcap"
    pose = PoseSample(
        stamp=98765.4321098765, position=(1, 2, 3), quaternion=(0, 0, 0, 1), parent="W", child="P"
    )
    with RecordingWriter(path) as rec:
        rec.write_message("cellctl/rec/plotter/palette", pose)
    [(_, back)] = list(read_bus_messages(path))
    assert isinstance(back, PoseSample)
    assert abs(back.stamp - pose.stamp) <= 1e-9
    assert back.position == pose.position and back.quaternion == pose.quaternion
    assert (back.parent, back.child) == ("W", "P")


def test_the_file_is_mcap_with_foxglove_frame_transforms(tmp_path: Path) -> None:
    path = tmp_path / "fox.mcap"
    with RecordingWriter(path) as rec:
        for k in range(20):
            for topic, message in examples(3.0 + 0.01 * k):
                rec.write_message(topic, message)
    checked: dict[str, int] = {}
    with path.open("rb") as stream:
        for schema, channel, record in make_reader(stream).iter_messages():
            assert schema is not None and schema.encoding == "jsonschema"
            assert channel.message_encoding == "json"
            kind = channel.metadata[KIND_METADATA]
            data, schema_doc = json.loads(record.data), json.loads(schema.data)
            assert schema_errors(data, schema_doc) == [], (channel.topic, data)
            if kind == "pose":
                assert schema.name == FRAME_TRANSFORM
                check_official_frame_transform(schema_doc)
                assert data["parent_frame_id"] == "S" and data["child_frame_id"] == "R"
                assert (
                    record.log_time
                    == data["timestamp"]["sec"] * 10**9 + (data["timestamp"]["nsec"])
                )
            else:
                assert schema.name == f"cellctl.{kind}"
                assert schema_doc["required"][0] == "stamp"
            checked[kind] = checked.get(kind, 0) + 1
    assert checked == {kind: 20 for kind in message_types()}


def check_official_frame_transform(schema: dict[str, Any]) -> None:
    """The structure of foxglove's FrameTransform JSON schema, field by field."""
    props = schema["properties"]
    assert schema["type"] == "object"
    assert set(schema["required"]) == {
        "timestamp",
        "parent_frame_id",
        "child_frame_id",
        "translation",
        "rotation",
    }
    time_props = props["timestamp"]["properties"]
    assert time_props["sec"] == {"type": "integer", "minimum": 0}
    assert time_props["nsec"] == {"type": "integer", "minimum": 0, "maximum": 999_999_999}
    assert props["parent_frame_id"]["type"] == props["child_frame_id"]["type"] == "string"
    for name, axes in (("translation", "xyz"), ("rotation", "xyzw")):
        assert props[name]["type"] == "object" and props[name]["required"] == list(axes)
        assert {a: p["type"] for a, p in props[name]["properties"].items()} == dict.fromkeys(
            axes, "number"
        )


def test_the_schema_of_a_kind_names_types_and_required_fields(tmp_path: Path) -> None:
    path = tmp_path / "s.mcap"
    with RecordingWriter(path) as rec:
        for topic, message in examples(1.0):
            rec.write_message(topic, message)
    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    schemas = {s.name: json.loads(s.data) for s in summary.schemas.values()}
    joint = schemas["cellctl.joint_state"]
    assert joint["required"] == ["stamp", "q"]
    assert joint["properties"]["q"] == {"type": "array", "items": {"type": "number"}}
    assert joint["additionalProperties"] is False
    task = schemas["cellctl.task_point"]["properties"]
    assert task["p_P"] == {
        "type": "array",
        "items": {"type": "number"},
        "minItems": 3,
        "maxItems": 3,
    }
    assert task["pen_down"] == {"type": "boolean"}
    assert schemas["cellctl.status"]["properties"]["rate_hz"] == {"type": "number"}
    assert schema_errors({"stamp": 1.0, "q": [1], "x": 2}, joint) == ["$: extra x"]


# ---- misuse and malformed files -----------------------------------------------------------


def test_a_topic_keeps_one_kind_and_plain_writes_stay_apart(tmp_path: Path) -> None:
    path = tmp_path / "mixed.mcap"
    status = Status(stamp=1.0, alive=True, rate_hz=10.0)
    with RecordingWriter(path) as rec:
        rec.write_message("cellctl/rec/a/status", status)
        rec.write("cellctl/rec/a/joints", {"stamp": 1.0, "q": [0.5]})
        with pytest.raises(ValueError, match=r"carries cellctl\.status messages, got a pose"):
            rec.write_message("cellctl/rec/a/status", example("pose", 1.0))
        with pytest.raises(ValueError, match=r"carries cellctl\.status messages, got a plain"):
            rec.write("cellctl/rec/a/status", {"stamp": 2.0})
        with pytest.raises(ValueError, match=r"plain JSON \(write\), got a status"):
            rec.write_message("cellctl/rec/a/joints", status)
        with pytest.raises(TypeError, match="not a bus message"):
            rec.write_message("cellctl/rec/a/x", {"stamp": 1.0})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="closed"):
        rec.write_message("cellctl/rec/a/status", status)
    assert list(read_bus_messages(path)) == [("cellctl/rec/a/status", status)]
    assert [m.topic for m in read_messages(path)] == [
        "cellctl/rec/a/status",
        "cellctl/rec/a/joints",
    ]


def _raw_recording(path: Path, kind: str, payload: bytes, schema_name: str = "x") -> None:
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema(schema_name, "jsonschema", b"{}")
        channel = writer.register_channel(
            "cellctl/rec/bad/s", "json", schema, {KIND_METADATA: kind}
        )
        writer.add_message(channel, 5, payload, 5)
        writer.finish()


@pytest.mark.parametrize(
    ("kind", "payload", "schema", "named"),
    [
        ("status", b'{"stamp": 1.0, "alive": "yes", "rate_hz": 1}', "x", "status.alive"),
        ("status", b"{not json", "x", "not JSON"),
        ("pose", b'{"timestamp": {"sec": 1, "nsec": 0}}', FRAME_TRANSFORM, "translation"),
        ("pose", b"[1, 2]", FRAME_TRANSFORM, "not a JSON object"),
    ],
)
def test_a_malformed_recorded_message_is_named(
    tmp_path: Path, kind: str, payload: bytes, schema: str, named: str
) -> None:
    path = tmp_path / "bad.mcap"
    _raw_recording(path, kind, payload, schema)
    with pytest.raises(
        ConfigError, match=rf"bad\.mcap: cellctl/rec/bad/s at log time 5 ns: .*{named}"
    ):
        list(read_bus_messages(path))


def test_an_unknown_kind_is_skipped_with_a_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    path = tmp_path / "future.mcap"
    _raw_recording(path, "hologram", b'{"stamp": 1.0}')
    with caplog.at_level(logging.WARNING, logger="cellctl.recording"):
        assert list(read_bus_messages(path)) == []
    assert "unknown kind 'hologram'" in caplog.text


# ---- threads and crashes ------------------------------------------------------------------


def test_writers_on_many_threads_lose_nothing(tmp_path: Path) -> None:
    path = tmp_path / "threads.mcap"
    threads, per_thread = 8, 400
    barrier = threading.Barrier(threads)

    def feed(rec: RecordingWriter, i: int) -> None:
        barrier.wait()
        for k in range(per_thread):
            stamp = 1.0 + k * 1e-3
            rec.write_message(f"cellctl/rec/dev{i}/status", Status(stamp, True, float(k)))
            rec.write_message("cellctl/rec/shared/status", Status(stamp, True, float(i)))

    with RecordingWriter(path, chunk_size=8 * 1024, flush_interval_s=0.01) as rec:
        workers = [threading.Thread(target=feed, args=(rec, i)) for i in range(threads)]
        for w in workers:
            w.start()
        for w in workers:
            w.join(timeout=30.0)
    read = list(read_bus_messages(path))
    assert len(read) == 2 * threads * per_thread == rec.messages
    for i in range(threads):
        mine = [m.message for m in read if m.topic == f"cellctl/rec/dev{i}/status"]
        assert [m.rate_hz for m in mine] == [float(k) for k in range(per_thread)]  # type: ignore[attr-defined]


KILLED_RECORDER = """
import os, signal, time
from cellctl.bus import PoseSample
from cellctl.recording import RecordingWriter
rec = RecordingWriter({path!r}, chunk_size={chunk}, flush_interval_s={interval})
for k in range({n}):
    rec.write_message("cellctl/rec/tracker/pose", PoseSample(
        stamp=k * 1e-3, position=(k * 1e-6, 0, 0), quaternion=(0, 0, 0, 1), parent="S", child="R"))
time.sleep({pause})
rec.write_message("cellctl/rec/tracker/pose", PoseSample(
    stamp={n} * 1e-3, position=(0, 0, 0), quaternion=(0, 0, 0, 1), parent="S", child="R"))
os.kill(os.getpid(), signal.SIGKILL)
"""


class KillCase(NamedTuple):
    chunk: int  # [bytes] chunk_size
    interval: float  # [s] flush_interval_s
    pause: float  # [s] before the last message
    at_least: int  # messages that must survive of 3001


@pytest.mark.parametrize(
    "case",
    [KillCase(16 * 1024, 60.0, 0.0, 2800), KillCase(1 << 30, 0.2, 0.3, 3001)],
    ids=["full-chunks", "flush-interval"],
)
def test_a_killed_recorder_leaves_what_it_had_flushed(
    tmp_path: Path, caplog: pytest.LogCaptureFixture, case: KillCase
) -> None:
    path = tmp_path / "killed.mcap"
    script = KILLED_RECORDER.format(
        path=str(path), chunk=case.chunk, interval=case.interval, n=3000, pause=case.pause
    )
    command = [sys.executable, "-c", script]
    result = subprocess.run(command, check=False, capture_output=True, timeout=60.0)
    assert result.returncode == -9, result.stderr.decode()
    with caplog.at_level(logging.WARNING, logger="cellctl.recording"):
        poses = [m.message for m in read_bus_messages(path)]
    assert case.at_least <= len(poses) <= 3001
    assert [p.stamp for p in poses] == [k / 1000 for k in range(len(poses))]
    assert f"ends early, without its summary (EndOfFile); recovered {len(poses)}" in caplog.text
    assert topics(path) == ["cellctl/rec/tracker/pose"]
    assert message_counts(path) is None  # no summary to count from
    assert len(list(read_messages(path))) == len(poses)


def test_a_foreign_file_is_still_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"this is not an mcap file")
    with pytest.raises(ConfigError, match=r"bad\.mcap: not a readable MCAP"):
        list(read_bus_messages(bad))
    with pytest.raises(ConfigError, match="cannot read"):
        list(read_bus_messages(tmp_path / "missing.mcap"))


def _status_recording(path: Path, n: int = 3000) -> None:
    """n Status messages over small chunks, closed properly (with its summary)."""
    with RecordingWriter(path, chunk_size=4 * 1024, flush_interval_s=60.0) as rec:
        for k in range(n):
            rec.write_message("cellctl/rec/dev/status", Status(1.0 + k * 1e-3, True, float(k)))


@pytest.mark.parametrize("cut", [1, 8, 30, 100, 200, 500, 2000])
def test_a_recording_cut_short_by_a_few_bytes_keeps_every_chunk(
    tmp_path: Path, caplog: pytest.LogCaptureFixture, cut: int
) -> None:
    """A copy interrupted near its end loses the summary. Before, cuts that tore the summary's
    records mid-field (a struct error, not the reader's own) refused the whole file."""
    whole, torn = tmp_path / "whole.mcap", tmp_path / "torn.mcap"
    _status_recording(whole)
    torn.write_bytes(whole.read_bytes()[:-cut])
    with caplog.at_level(logging.WARNING, logger="cellctl.recording"):
        rates = [m.message.rate_hz for m in read_bus_messages(torn)]  # type: ignore[attr-defined]
    assert rates == [float(k) for k in range(3000)]
    assert "ends early, without its summary" in caplog.text


def test_a_damaged_chunk_is_skipped_and_named_and_the_rest_is_read(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """Bytes flipped inside one chunk of a file whose summary is whole: before, the reader's
    error refused the whole file (or the damage went unseen: the CRCs were not checked)."""
    path = tmp_path / "damaged.mcap"
    _status_recording(path)
    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) > 4
    hit = chunks[2]
    data = bytearray(path.read_bytes())
    middle = hit.chunk_start_offset + hit.chunk_length // 2
    data[middle : middle + 4] = bytes(b ^ 0xFF for b in data[middle : middle + 4])
    path.write_bytes(bytes(data))
    with caplog.at_level(logging.WARNING, logger="cellctl.recording"):
        rates = [m.message.rate_hz for m in read_bus_messages(path)]  # type: ignore[attr-defined]
    assert f"the chunk at byte {hit.chunk_start_offset}" in caplog.text
    assert "damaged" in caplog.text
    assert 0 < 3000 - len(rates) < 2 * 3000 / len(chunks)  # one chunk's worth lost, no more
    assert rates == sorted(rates) and rates[0] == 0.0 and rates[-1] == 2999.0


def test_a_torn_recording_warns_once_when_its_topics_are_asked_first(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """topics() and then the messages, as `--recording --axis` reads: one warning, not two."""
    whole, torn = tmp_path / "whole.mcap", tmp_path / "torn.mcap"
    _status_recording(whole)
    torn.write_bytes(whole.read_bytes()[:-100])
    with caplog.at_level(logging.WARNING, logger="cellctl.recording"):
        assert topics(torn) == ["cellctl/rec/dev/status"]
        assert len(list(read_messages(torn))) == 3000
    assert sum("ends early" in r.getMessage() for r in caplog.records) == 1
