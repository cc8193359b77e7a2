"""The wire format: one JSON object per message, exactly the message's fields.

`decode` rejects anything that is not exactly a valid message of the expected kind: bytes that
are not UTF-8 JSON, a non-object, duplicate, missing or unknown fields, and every field check of
the message class. Its MessageError names the key, the field and the value.

Two paths give the same result. The fast one (msgspec, about 2 µs for a pose against 20 µs)
only ever accepts: it parses into a per-kind msgspec schema that checks every field's type and
tuple length and refuses unknown fields and out-of-range numbers (strict JSON has no NaN or
infinity, and msgspec refuses literals past the float range), then applies the same
``stamp ≥ 0`` and ``_check`` as the message's constructor. Anything it does not accept (and a
payload whose key count it cannot vouch for, see `_fast_decode`) goes to the strict path, which
is the reference: the stdlib parser and the message's own constructor, whose MessageError names
the field. So a malformed payload costs the slow path's time and gets exactly its error.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from typing import Any, NamedTuple, TypeVar, overload

import msgspec

from cellctl.bus.errors import MessageError
from cellctl.bus.messages import Message, _coerce, _field_types, message_type

M = TypeVar("M", bound=Message)

MAX_PAYLOAD_BYTES = 1 << 20  # larger payloads are rejected before parsing
ENCODING = "application/json"

_ENCODER = msgspec.json.Encoder()


def encode(message: Message) -> bytes:
    """The payload of `message` (compact JSON, UTF-8)."""
    if not isinstance(message, Message):
        raise MessageError("<unknown>", "<message>", "is not a cellctl message", value=message)
    payload = _ENCODER.encode(message)
    if b"null" in payload:
        # msgspec writes a non-finite float as null; a validated message holds none, but one
        # built around the constructor might: the stdlib refuses it (ValueError), as before.
        # (A string that merely contains "null" comes out the same, stdlib-encoded.)
        return _encode_strict(message)
    return payload


def _encode_strict(message: Message) -> bytes:
    return json.dumps(message.to_dict(), allow_nan=False, separators=(",", ":")).encode()


@overload
def decode(kind: type[M], payload: bytes, *, key: str | None = None) -> M: ...
@overload
def decode(kind: str, payload: bytes, *, key: str | None = None) -> Message: ...
def decode(kind: type[Message] | str, payload: bytes, *, key: str | None = None) -> Message:
    """The message of `kind` in `payload`, or MessageError naming `key`, the field and the value."""
    cls = message_type(kind) if isinstance(kind, str) else kind
    if type(payload) is bytes and len(payload) <= MAX_PAYLOAD_BYTES:
        schema = _SCHEMAS.get(cls, _UNBUILT)
        if schema is _UNBUILT:
            schema = _SCHEMAS[cls] = _build_schema(cls)
        if schema is not None:
            message = _fast_decode(cls, schema, payload)
            if message is not None:
                return message
    try:
        return _decode(cls, payload)
    except MessageError as error:
        if key is None:
            raise
        raise error.at_key(key) from None


# ------------------------------------------------------------------------------ fast path


class _Schema(NamedTuple):
    decoder: msgspec.json.Decoder[Any]
    required: int  # fields without a default: always present when the schema accepts
    optional: tuple[tuple[str, object], ...]  # (name, default as the constructor keeps it)


_UNBUILT: Any = object()
_SCHEMAS: dict[type[Message], _Schema | None] = {}
_WIRE_TYPES = (float, bool, str)


def _wire_type(tp: Any) -> Any:
    """The msgspec type checking what `messages._coerce` checks for `tp`, or None."""
    if tp in _WIRE_TYPES:
        return tp
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if args == (float, Ellipsis) or (args and all(a is float for a in args)):
            return tp
    return None


_NO_DEFAULT: Any = object()


def _default(cls: type[Message], field: dataclasses.Field[Any], tp: Any) -> object:
    """The field's default as the constructor would store it (coerced: every wire type is
    immutable, so one value serves every message), or _NO_DEFAULT."""
    if field.default is not dataclasses.MISSING:
        value = field.default
    elif field.default_factory is not dataclasses.MISSING:
        value = field.default_factory()
    else:
        return _NO_DEFAULT
    return _coerce(cls.kind, field.name, tp, value)


def _build_schema(cls: type[Message]) -> _Schema | None:
    """The msgspec schema of `cls`, or None when the fast path cannot stand in for its
    constructor (a field type it does not know, its own __post_init__, no instance __dict__,
    a default its constructor refuses)."""
    if cls.__post_init__ is not Message.__post_init__:
        return None
    try:
        object.__new__(cls).__dict__  # noqa: B018  # slots would leave no __dict__ to fill
    except AttributeError:
        return None
    by_name = {f.name: f for f in dataclasses.fields(cls)}
    wire: list[tuple[str, Any] | tuple[str, Any, Any]] = []
    optional: list[tuple[str, object]] = []
    for name, tp in _field_types(cls):
        wire_tp = _wire_type(tp)
        if wire_tp is None:
            return None
        try:
            default = _default(cls, by_name[name], tp)
        except MessageError:  # a default its own constructor refuses: leave it to that
            return None
        if default is _NO_DEFAULT:
            wire.append((name, wire_tp))
        else:
            wire.append((name, wire_tp | msgspec.UnsetType, msgspec.UNSET))
            optional.append((name, default))
    struct = msgspec.defstruct(f"_{cls.__name__}Wire", wire, forbid_unknown_fields=True)
    return _Schema(msgspec.json.Decoder(struct), len(wire) - len(optional), tuple(optional))


def _fast_decode(cls: type[M], schema: _Schema, payload: bytes) -> M | None:
    """The message, or None: let the strict path decide (and name what is wrong)."""
    try:
        values = msgspec.structs.asdict(schema.decoder.decode(payload))
    except (msgspec.DecodeError, msgspec.ValidationError):
        return None
    present = schema.required
    for name, default in schema.optional:
        if values[name] is msgspec.UNSET:
            values[name] = default
        else:
            present += 1
    # msgspec keeps the last of duplicate keys. Every key is followed by one ':' outside the
    # strings, so more ':' than fields present means a duplicate or a ':' in a string value:
    # the strict path tells them apart.
    if payload.count(b":") != present:
        return None
    if values["stamp"] < 0.0:
        return None
    message = object.__new__(cls)
    message.__dict__.update(values)  # the fields, as the constructor would have set them
    try:
        message._check()
    except MessageError:
        return None
    return message


# ---------------------------------------------------------------------------- strict path


def _no_duplicates(pairs: list[tuple[str, object]]) -> dict[str, object]:
    result: dict[str, object] = {}
    for name, value in pairs:
        if name in result:
            raise _DuplicateFieldError(name)
        result[name] = value
    return result


class _DuplicateFieldError(ValueError):
    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.name = name


def _decode(cls: type[Message], payload: bytes) -> Message:
    name = cls.kind
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise MessageError(
            name, "<payload>", f"is {len(payload)} bytes, more than {MAX_PAYLOAD_BYTES}"
        )
    try:
        text = payload.decode("utf-8")
    except UnicodeDecodeError as error:
        raise MessageError(
            name,
            "<payload>",
            f"is not UTF-8 ({error.reason} at byte {error.start})",
            value=payload[:40],
        ) from None
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates)
    except _DuplicateFieldError as error:
        raise MessageError(name, error.name, "appears more than once") from None
    except json.JSONDecodeError as error:
        raise MessageError(
            name, "<payload>", f"is not JSON ({error.msg} at char {error.pos})", value=text[:40]
        ) from None
    if not isinstance(data, dict):
        raise MessageError(name, "<payload>", "is not a JSON object", value=data)
    expected = cls.field_names()
    unknown = [f for f in data if f not in expected]
    if unknown:
        raise MessageError(
            name, unknown[0], f"is not a field of {name}; fields: {', '.join(expected)}"
        )
    required = [f.name for f in _required_fields(cls)]
    missing = [f for f in required if f not in data]
    if missing:
        raise MessageError(name, missing[0], f"is missing (required: {', '.join(required)})")
    return cls(**data)


def _required_fields(cls: type[Message]) -> list[dataclasses.Field[object]]:
    return [
        f
        for f in dataclasses.fields(cls)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
