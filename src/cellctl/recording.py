"""Recordings: MCAP files of JSON messages with JSON schemas, as Foxglove opens them.

Topics follow the bus keys, `cellctl/<cell>/<device>/<stream>`. Every message carries `stamp`,
the cell-clock time its data was sampled [s]; MCAP's log time is the same instant in ns.

Two ways to write:

- `write(topic, dict)`: a plain JSON object, with a schema guessed from its values;
- `write_message(topic, message)`: a bus message (`cellctl.bus.messages`). A `PoseSample` is
  written as a `foxglove.FrameTransform`, so Foxglove's 3-D panel shows the frames; every other
  kind as its JSON wire form (`cellctl.bus.codec`) with the schema `cellctl.<kind>` derived
  from the message's fields. The channel's metadata `cellctl.kind` names the kind, and
  `read_bus_messages` rebuilds the typed messages from it (FrameTransforms back to PoseSamples,
  their stamps to the nanosecond, MCAP's and Foxglove's resolution).

The writer is safe to feed from several threads (Zenoh callbacks) and against a crash: messages
go into compressed chunks that reach the file when they fill (`chunk_size`) or every
`flush_interval_s`, so a killed recorder loses at most the last interval. The readers recover
what a truncated file holds, and skip a damaged chunk of a whole one (each with a logged
warning), instead of refusing all of it.
"""

from __future__ import annotations

import dataclasses
import heapq
import json
import logging
import threading
import time
import typing
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, NamedTuple

from mcap.data_stream import ReadDataStream
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Channel, Chunk, ChunkIndex, Schema
from mcap.records import Message as McapMessage
from mcap.stream_reader import breakup_chunk
from mcap.summary import Summary
from mcap.writer import Writer

from cellctl.bus.codec import decode, encode
from cellctl.bus.errors import MessageError
from cellctl.bus.messages import Message as BusMessage
from cellctl.bus.messages import PoseSample, message_types
from cellctl.errors import ConfigError

logger = logging.getLogger("cellctl.recording")

_JSON_TYPES = {bool: "boolean", int: "number", float: "number", str: "string"}

KIND_METADATA = "cellctl.kind"
"""Channel metadata key naming the bus message kind a channel carries."""

FRAME_TRANSFORM = "foxglove.FrameTransform"
"""Schema name of the channels PoseSamples are written to."""

CHUNK_SIZE = 256 * 1024  # [bytes] a chunk is written out when it grows past this
FLUSH_INTERVAL_S = 1.0  # [s] of wall time: the open chunk is written out at least this often

_NS_PER_S = 1_000_000_000


def _vector(title: str, axes: str, what: str) -> dict[str, Any]:
    return {
        "title": title,
        "description": what,
        "type": "object",
        "properties": {a: {"type": "number", "description": f"{a} component"} for a in axes},
        "required": list(axes),
    }


FRAME_TRANSFORM_SCHEMA: dict[str, Any] = {
    "title": FRAME_TRANSFORM,
    "description": "The pose of frame child_frame_id in frame parent_frame_id at timestamp.",
    "type": "object",
    "properties": {
        "timestamp": {
            "title": "time",
            "description": "When the pose was sampled (cell clock)",
            "type": "object",
            "properties": {
                "sec": {"type": "integer", "minimum": 0},
                "nsec": {"type": "integer", "minimum": 0, "maximum": _NS_PER_S - 1},
            },
        },
        "parent_frame_id": {"type": "string", "description": "The frame the pose is given in"},
        "child_frame_id": {"type": "string", "description": "The frame whose pose this is"},
        "translation": _vector("foxglove.Vector3", "xyz", "Child origin in the parent [m]"),
        "rotation": _vector("foxglove.Quaternion", "xyzw", "Child orientation in the parent"),
    },
    "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
}
"""Foxglove's FrameTransform message (its JSON schema form): what its 3-D panel reads."""


def _schema_of(message: Mapping[str, Any], title: str) -> dict[str, Any]:
    """A JSON schema naming each field's type (arrays of numbers as such)."""
    props: dict[str, Any] = {}
    for key, value in message.items():
        if isinstance(value, list | tuple):
            props[key] = {"type": "array", "items": {"type": "number"}}
        else:
            props[key] = {"type": _JSON_TYPES.get(type(value), "object")}
    return {"title": title, "type": "object", "properties": props, "required": ["stamp"]}


def _field_schema(kind: str, name: str, tp: Any) -> dict[str, Any]:
    if tp in (float, bool, str):
        return {"type": _JSON_TYPES[tp]}
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        items: dict[str, Any] = {"type": "array", "items": {"type": "number"}}
        if args[-1] is not Ellipsis:
            items |= {"minItems": len(args), "maxItems": len(args)}
        return items
    raise TypeError(f"{kind}.{name}: no JSON schema for field type {tp!r}")  # a schema bug


def message_schema(cls: type[BusMessage]) -> dict[str, Any]:
    """The JSON schema of a bus message kind's wire form: its fields, their types, which are
    required (those without a default); no other fields allowed, as the codec decodes."""
    hints = typing.get_type_hints(cls)
    fields = dataclasses.fields(cls)
    doc = (cls.__doc__ or "").strip().split("\n\n")[0]
    return {
        "title": f"cellctl.{cls.kind}",
        "description": " ".join(doc.split()),
        "type": "object",
        "properties": {f.name: _field_schema(cls.kind, f.name, hints[f.name]) for f in fields},
        "required": [
            f.name
            for f in fields
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        ],
        "additionalProperties": False,
    }


def _stamp_ns(stamp: float) -> int:
    return round(stamp * _NS_PER_S)


def frame_transform(pose: PoseSample) -> dict[str, Any]:
    """The foxglove.FrameTransform of a PoseSample (its stamp to the nanosecond)."""
    sec, nsec = divmod(_stamp_ns(pose.stamp), _NS_PER_S)
    x, y, z = pose.position
    qx, qy, qz, qw = pose.quaternion
    return {
        "timestamp": {"sec": sec, "nsec": nsec},
        "parent_frame_id": pose.parent,
        "child_frame_id": pose.child,
        "translation": {"x": x, "y": y, "z": z},
        "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
    }


def pose_from_frame_transform(data: Mapping[str, Any]) -> PoseSample:
    """The PoseSample of a foxglove.FrameTransform; MessageError names what is wrong."""
    try:
        ts, tr, rot = data["timestamp"], data["translation"], data["rotation"]
        sec, nsec = ts["sec"], ts["nsec"]
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in (sec, nsec)):
            raise MessageError("pose", "timestamp", "sec and nsec must be integers", value=ts)
        return PoseSample(
            stamp=(sec * _NS_PER_S + nsec) / _NS_PER_S,
            position=(tr["x"], tr["y"], tr["z"]),
            quaternion=(rot["x"], rot["y"], rot["z"], rot["w"]),
            parent=data["parent_frame_id"],
            child=data["child_frame_id"],
        )
    except (KeyError, TypeError) as exc:
        raise MessageError("pose", "<FrameTransform>", f"lacks or mistypes {exc}") from None


class RecordingWriter:
    """Writes messages to an MCAP file; use as a context manager so the file is always closed.

    Thread-safe: `write`, `write_message`, `flush` and `close` may be called from any thread.
    Chunks of at most about `chunk_size` bytes reach the file when full, and the open one at
    least every `flush_interval_s` [s] of wall time: what a crash loses is bounded by both.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_size: int = CHUNK_SIZE,
        flush_interval_s: float = FLUSH_INTERVAL_S,
    ) -> None:
        if not flush_interval_s > 0.0:
            raise ValueError(
                f"recording {path}: flush_interval_s must be > 0, got {flush_interval_s}"
            )
        self.path = Path(path)
        self.flush_interval_s = flush_interval_s
        self._lock = threading.Lock()
        self._file: IO[bytes] = self.path.open("wb")
        self._writer = Writer(self._file, chunk_size=chunk_size)
        self._writer.start(profile="", library="cellctl")
        self._channels: dict[str, tuple[int, str | None]] = {}  # topic -> (channel, kind)
        self._kind_schemas: dict[str, int] = {}
        self._sequence = 0
        self._flushed_at = time.monotonic()
        self._closed = False

    @property
    def messages(self) -> int:
        """How many messages have been written."""
        return self._sequence

    def write(self, topic: str, message: Mapping[str, Any]) -> None:
        """Append one plain JSON message; `message["stamp"]` [s] gives its time."""
        stamp = message.get("stamp")
        if not isinstance(stamp, int | float):
            raise ValueError(f"recording {self.path}: message on {topic} has no numeric 'stamp'")
        data = json.dumps(message).encode()
        with self._lock:
            channel = self._channel(topic, None, lambda: self._plain_schema(topic, message))
            self._add(channel, _stamp_ns(stamp), data)

    def write_message(self, topic: str, message: BusMessage) -> None:
        """Append one bus message: a PoseSample as a foxglove.FrameTransform, any other kind as
        its wire JSON with the schema `cellctl.<kind>`. A topic carries one kind."""
        if not isinstance(message, BusMessage):
            raise TypeError(f"recording {self.path}: {message!r} on {topic} is not a bus message")
        if isinstance(message, PoseSample):
            data = json.dumps(frame_transform(message), separators=(",", ":")).encode()
        else:
            data = encode(message)
        kind = message.kind
        with self._lock:
            channel = self._channel(topic, kind, lambda: self._message_schema(type(message)))
            self._add(channel, _stamp_ns(message.stamp), data)

    def flush(self) -> None:
        """Write out the open chunk now (the file stays open)."""
        with self._lock:
            if not self._closed:
                self._flush()

    def close(self) -> None:
        """Finish the file (summary, indexes) and close it. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.finish()  # type: ignore[no-untyped-call]
            finally:
                self._file.close()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()  # also on an exception: what was recorded stays readable

    # ---- under the lock --------------------------------------------------------------------

    def _channel(self, topic: str, kind: str | None, schema: Callable[[], int]) -> int:
        if self._closed:
            raise ValueError(f"recording {self.path}: closed; cannot write {topic}")
        known = self._channels.get(topic)
        if known is not None:
            if known[1] != kind:
                was = f"cellctl.{known[1]} messages" if known[1] else "plain JSON (write)"
                now = f"a {kind} message" if kind else "a plain JSON message"
                raise ValueError(f"recording {self.path}: {topic} carries {was}, got {now}")
            return known[0]
        channel = self._writer.register_channel(
            topic=topic,
            message_encoding="json",
            schema_id=schema(),
            metadata={KIND_METADATA: kind} if kind else {},
        )
        self._channels[topic] = (channel, kind)
        return channel

    def _plain_schema(self, topic: str, message: Mapping[str, Any]) -> int:
        title = topic.rsplit("/", 1)[-1]
        return int(
            self._writer.register_schema(
                name=f"cellctl.{title}",
                encoding="jsonschema",
                data=json.dumps(_schema_of(message, title)).encode(),
            )
        )

    def _message_schema(self, cls: type[BusMessage]) -> int:
        schema_id = self._kind_schemas.get(cls.kind)
        if schema_id is None:
            name, schema = (
                (FRAME_TRANSFORM, FRAME_TRANSFORM_SCHEMA)
                if cls is PoseSample
                else (f"cellctl.{cls.kind}", message_schema(cls))
            )
            schema_id = int(
                self._writer.register_schema(
                    name=name, encoding="jsonschema", data=json.dumps(schema).encode()
                )
            )
            self._kind_schemas[cls.kind] = schema_id
        return schema_id

    def _add(self, channel: int, ns: int, data: bytes) -> None:
        self._writer.add_message(
            channel_id=channel, log_time=ns, publish_time=ns, data=data, sequence=self._sequence
        )
        self._sequence += 1
        if time.monotonic() - self._flushed_at >= self.flush_interval_s:
            self._flush()

    def _flush(self) -> None:
        self._writer.flush()  # type: ignore[no-untyped-call]  # the open chunk, then the file
        self._flushed_at = time.monotonic()


# ---- reading ------------------------------------------------------------------------------

_Record = tuple[Schema | None, Channel, McapMessage]


def _records(
    path: Path, topics: Iterable[str] | None = None, *, quiet: bool = False
) -> Iterator[_Record]:
    """Every message of the file in log-time order, with its channel and schema.

    A file without its summary (a recorder killed, a recording still being written) is read
    front to back as far as it is intact, with a warning; a torn last record is dropped.
    """
    wanted = list(topics) if topics else None
    try:
        stream = path.open("rb")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read recording: {exc.strerror}") from exc
    with stream:
        try:
            reader = make_reader(stream)
            try:
                summary = reader.get_summary()
            except Exception:  # a torn tail: no footer to find the summary by
                summary = None
            if summary is not None and summary.chunk_indexes:
                yield from _by_chunk(path, stream, summary, wanted)
                return
            stream.seek(0)
            yield from _recover(path, stream, wanted, quiet=quiet)
        except ConfigError:
            raise
        except Exception as exc:  # the mcap reader's own errors: a foreign or corrupt file
            detail = str(exc) or type(exc).__name__  # an empty file's EndOfFile says nothing
            raise ConfigError(f"{path}: not a readable MCAP recording: {detail}") from exc


def _by_chunk(
    path: Path, stream: IO[bytes], summary: Summary, topics: list[str] | None
) -> Iterator[_Record]:
    """The messages of a file with its summary, chunk by chunk in log-time order. A chunk that
    cannot be read (its bytes damaged: the CRC, the compression or a record fails) is skipped
    with a warning naming its time range; the other chunks' messages all come out."""
    chunks = sorted(
        summary.chunk_indexes, key=lambda c: (c.message_start_time, c.chunk_start_offset)
    )
    pending: list[tuple[int, int, int, _Record]] = []  # (log time, chunk, index, record): a heap
    for k, index in enumerate(chunks):
        for i, message in enumerate(_chunk_messages(path, stream, index)):
            channel = summary.channels.get(message.channel_id)
            if channel is None or (topics is not None and channel.topic not in topics):
                continue
            schema = summary.schemas.get(channel.schema_id) if channel.schema_id else None
            heapq.heappush(pending, (message.log_time, k, i, (schema, channel, message)))
        # Chunks may overlap in time: release only what no later chunk can precede.
        later = chunks[k + 1].message_start_time if k + 1 < len(chunks) else None
        while pending and (later is None or pending[0][0] < later):
            yield heapq.heappop(pending)[3]


def _chunk_messages(path: Path, stream: IO[bytes], index: ChunkIndex) -> list[McapMessage]:
    try:
        stream.seek(index.chunk_start_offset + 1 + 8)  # past the record's opcode and length
        chunk = Chunk.read(ReadDataStream(stream))
        return [r for r in breakup_chunk(chunk, validate_crc=True) if isinstance(r, McapMessage)]
    except Exception as exc:  # damaged bytes: any of the reader's or the decompressor's errors
        logger.warning(
            "%s: the chunk at byte %d (log time %.6f–%.6f s) is damaged (%s: %s); its messages "
            "are skipped, the rest are read",
            path,
            index.chunk_start_offset,
            index.message_start_time * 1e-9,
            index.message_end_time * 1e-9,
            type(exc).__name__,
            exc,
        )
        return []


def _recover(
    path: Path, stream: IO[bytes], topics: list[str] | None, *, quiet: bool = False
) -> Iterator[_Record]:
    records: list[_Record] = []
    reader = NonSeekingReader(stream)
    try:
        records.extend(reader.iter_messages(topics=topics, log_time_order=False))
    except Exception as exc:  # a torn record: the mcap reader's errors, struct's, the codec's
        detail = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        (logger.debug if quiet else logger.warning)(
            "%s: the recording ends early, without its summary (%s); recovered %d messages",
            path,
            detail,
            len(records),
        )
    records.sort(key=lambda r: r[2].log_time)
    yield from records


@dataclass(frozen=True)
class Message:
    topic: str
    stamp: float  # [s]
    data: dict[str, Any]


def read_messages(path: str | Path, topics: set[str] | None = None) -> Iterator[Message]:
    """Messages of a recording in log-time order, optionally of some topics only, as the JSON
    objects recorded (PoseSamples as their FrameTransform objects)."""
    path = Path(path)
    for _, channel, message in _records(path, topics):
        if channel.message_encoding != "json":
            continue
        try:
            data = json.loads(message.data)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{path}: malformed JSON message on {channel.topic}: {exc}") from exc
        yield Message(channel.topic, message.log_time * 1e-9, data)


class RecordedMessage(NamedTuple):
    """One bus message of a recording and the topic it was recorded on."""

    topic: str
    message: BusMessage


def read_bus_messages(
    path: str | Path, topics: Iterable[str] | None = None
) -> Iterator[RecordedMessage]:
    """The bus messages of a recording (channels written by `write_message`), typed and
    validated, in log-time order; optionally of some topics only. Plain `write` channels are
    skipped, and so are kinds this cellctl does not know (with a warning); a malformed message
    is a ConfigError naming the file, the topic and the field."""
    path = Path(path)
    kinds = message_types()
    unknown: set[str] = set()
    for schema, channel, record in _records(path, topics):
        kind = channel.metadata.get(KIND_METADATA)
        if not kind:
            continue
        cls = kinds.get(kind)
        if cls is None:
            if channel.topic not in unknown:
                unknown.add(channel.topic)
                logger.warning("%s: %s carries unknown kind %r; skipped", path, channel.topic, kind)
            continue
        at = f"{path}: {channel.topic} at log time {record.log_time} ns"
        try:
            if schema is not None and schema.name == FRAME_TRANSFORM:
                data = json.loads(record.data)
                if not isinstance(data, dict):
                    raise MessageError(kind, "<payload>", "is not a JSON object", value=data)
                message: BusMessage = pose_from_frame_transform(data)
            else:
                message = decode(cls, record.data)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{at}: not JSON: {exc}") from None
        except MessageError as exc:
            raise ConfigError(f"{at}: {exc}") from None
        yield RecordedMessage(channel.topic, message)


def _summary_channels(path: str | Path) -> tuple[dict[int, Channel], dict[int, int]] | None:
    """The channels and message counts per channel id of the summary, if it is intact."""
    try:
        with Path(path).open("rb") as stream:
            try:
                summary = make_reader(stream).get_summary()
            except Exception:  # no intact summary: a torn file
                return None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read recording: {exc.strerror}") from exc
    if summary is None:
        return None
    if summary.statistics is None:
        return None
    return dict(summary.channels), dict(summary.statistics.channel_message_counts)


def topics(path: str | Path) -> list[str]:
    """The topics a recording holds (of a torn file: those with messages recovered)."""
    found = _summary_channels(path)
    if found is not None:
        return sorted({c.topic for c in found[0].values()})
    # quiet: whoever asks for the topics reads the messages next, and that read warns once
    return sorted({channel.topic for _, channel, _ in _records(Path(path), quiet=True)})


def bus_kinds(path: str | Path) -> dict[str, str] | None:
    """The kind each bus-message topic carries, from the recording's summary; None for a file
    without one (a torn file: the kinds show as its messages are read)."""
    found = _summary_channels(path)
    if found is None:
        return None
    return {
        c.topic: c.metadata[KIND_METADATA]
        for c in found[0].values()
        if c.metadata.get(KIND_METADATA)
    }


def message_counts(path: str | Path) -> dict[str, int] | None:
    """Messages per topic from the recording's summary; None for a file without one."""
    found = _summary_channels(path)
    if found is None:
        return None
    channels, counts = found
    return {channels[cid].topic: n for cid, n in counts.items() if cid in channels}


JOINTS_STREAM = "joints"
"""An arm's per-tick stream: `q` encoder angles [rad], `tau` commanded torques [N·m] (what the
servo asked of the drives), `q_ref` / `v_ref` the setpoint, each a list over the joints."""


def joints_topic(cell: str, device: str) -> str:
    return f"cellctl/{cell}/{device}/{JOINTS_STREAM}"
