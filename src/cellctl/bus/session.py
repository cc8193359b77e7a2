"""`Bus`: one process's Zenoh session, with typed publishers, validating subscribers and
liveliness. Close it explicitly (or use ``with``): a safe stop never waits for the collector.

Callbacks (`on_message`, `on_reject`, device changes) run on a Python thread zenoh dedicates
to each subscription, not on its network thread, one sample at a time in arrival order.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any, Generic, NamedTuple, Protocol, TypeVar

import zenoh

from cellctl.bus import clock
from cellctl.bus.codec import ENCODING, decode, encode
from cellctl.bus.config import BusConfig
from cellctl.bus.errors import BusError, MessageError
from cellctl.bus.keys import device_key, devices_of
from cellctl.bus.messages import Message

M = TypeVar("M", bound=Message)
logger = logging.getLogger("cellctl.bus")
_PUT = zenoh.SampleKind.PUT

_LOG_FIRST_REJECTS = 10  # each subscription logs its first rejections in full ...
_LOG_EVERY_REJECT = 100  # ... then one in this many, with the running count


class _Undeclarable(Protocol):
    def undeclare(self) -> None: ...


def _check_key_expr(key: str, *, concrete: bool) -> str:
    if not isinstance(key, str):
        raise BusError(f"key {key!r} is not a string")
    if concrete and ("*" in key or "$" in key):
        raise BusError(f"key {key!r}: a publisher's key must be concrete (no '*', no '$*')")
    try:
        zenoh.KeyExpr(key)
    except zenoh.ZError as error:
        raise BusError(f"key {key!r} is not a valid Zenoh key expression: {error}") from None
    return key


class Publisher(Generic[M]):
    """Puts messages of one kind on one key. Get one from `Bus.publisher`."""

    def __init__(self, key: str, kind: type[M], publisher: Any) -> None:
        self.key = key
        self.kind = kind
        self.sent = 0  # messages put
        self._publisher = publisher

    def put(self, message: M) -> None:
        """Encode and publish `message` (already validated when it was built)."""
        if type(message) is not self.kind:
            raise MessageError(
                self.kind.kind,
                "<message>",
                f"publisher takes {self.kind.__name__}, got {type(message).__name__}",
                key=self.key,
            )
        self.put_raw(encode(message))

    def put_raw(self, payload: bytes) -> None:
        """Publish bytes as they are, bypassing the codec: for bridges and fault injection.
        Subscribers still validate them."""
        try:
            self._publisher.put(payload)
        except zenoh.ZError as error:
            raise BusError(f"{self.key}: put failed: {error}") from None
        self.sent += 1

    @property
    def matched(self) -> bool:
        """Whether any subscriber anywhere matches this key now."""
        # `matching_status` itself is an object, always true: its `matching` is the answer.
        return bool(self._publisher.matching_status.matching)

    def wait_matched(self, timeout: float) -> bool:
        """Block up to `timeout` [s] until a subscriber matches; whether one did."""
        deadline = time.monotonic() + timeout
        while not self.matched:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.001)
        return True

    def undeclare(self) -> None:
        self._publisher.undeclare()


class Subscription(Generic[M]):
    """Decodes every sample on a key expression; valid messages go to `on_message`, malformed
    ones to `on_reject` (and the log) and never to `on_message`."""

    def __init__(
        self,
        key: str,
        kind: type[M],
        on_message: Callable[[M], None],
        on_reject: Callable[[MessageError], None] | None,
        on_keyed: Callable[[str, M], None] | None = None,
    ) -> None:
        self.key = key
        self._on_keyed = on_keyed
        self.kind = kind
        self.received = 0  # valid messages delivered to on_message
        self.rejected = 0  # malformed samples refused
        self.callback_errors = 0  # exceptions raised by on_message/on_reject (logged)
        self.last_rejection: MessageError | None = None
        self._on_message = on_message
        self._on_reject = on_reject
        self._subscriber: Any = None
        self._active = True

    def _handle(self, sample: Any) -> None:
        if not self._active:
            return
        try:
            if sample.kind != _PUT:
                raise MessageError(
                    self.kind.kind,
                    "<sample>",
                    "is a DELETE; cellctl streams carry PUTs only",
                )
            message = decode(self.kind, sample.payload.to_bytes())
        except MessageError as error:
            self._reject(error.at_key(str(sample.key_expr)))
            return
        self.received += 1
        if self._on_keyed is not None:
            sample_key = str(sample.key_expr)
            self._call(lambda m: self._on_keyed(sample_key, m), message)  # type: ignore[misc]
        else:
            self._call(self._on_message, message)

    def _reject(self, error: MessageError) -> None:
        self.rejected += 1
        self.last_rejection = error
        n = self.rejected
        if n <= _LOG_FIRST_REJECTS or n % _LOG_EVERY_REJECT == 0:
            logger.warning("rejected message #%d: %s", n, error)
        if self._on_reject is not None:
            self._call(self._on_reject, error)

    def _call(self, function: Callable[[Any], None], argument: object) -> None:
        try:
            function(argument)
        except Exception:
            self.callback_errors += 1
            logger.exception("%s: callback %r raised", self.key, function)

    def undeclare(self) -> None:
        self._active = False
        if self._subscriber is not None:
            self._subscriber.undeclare()
            self._subscriber = None


class AliveToken:
    """A device's liveliness token; withdrawn by `undeclare`, by `Bus.close`, or when the
    process or its link dies."""

    def __init__(self, key: str, token: Any) -> None:
        self.key = key
        self._token = token

    def undeclare(self) -> None:
        if self._token is not None:
            self._token.undeclare()
            self._token = None


class DeviceEvent(NamedTuple):
    """A device appearing or disappearing."""

    device: str
    up: bool  # True: token appeared; False: withdrawn or lost
    at: float  # [s] cell clock when this process learned of it


class DeviceWatcher:
    """Tracks which devices of a cell hold a liveliness token."""

    def __init__(self, cell: str, on_change: Callable[[DeviceEvent], None] | None) -> None:
        self.cell = cell
        self.events: list[DeviceEvent] = []  # every change seen, in order
        self._on_change = on_change
        self._alive: set[str] = set()
        self._changed = threading.Condition()
        self._subscriber: Any = None

    def _handle(self, sample: Any) -> None:
        device = str(sample.key_expr).rsplit("/", 1)[-1]
        event = DeviceEvent(device, sample.kind == zenoh.SampleKind.PUT, clock.now())
        with self._changed:
            if event.up:
                self._alive.add(device)
            else:
                self._alive.discard(device)
            self.events.append(event)
            self._changed.notify_all()
        logger.info("cell %s: device %s %s", self.cell, device, "up" if event.up else "down")
        if self._on_change is not None:
            try:
                self._on_change(event)
            except Exception:
                logger.exception("cell %s: device watcher callback raised", self.cell)

    def alive(self) -> frozenset[str]:
        """The devices whose token is present now."""
        with self._changed:
            return frozenset(self._alive)

    def wait(self, device: str, *, up: bool = True, timeout: float) -> bool:
        """Block up to `timeout` [s] until `device` is up (or down); whether it got there."""
        with self._changed:
            return self._changed.wait_for(lambda: (device in self._alive) == up, timeout)

    def undeclare(self) -> None:
        if self._subscriber is not None:
            self._subscriber.undeclare()
            self._subscriber = None


class Bus:
    """One Zenoh session. ``with Bus(config) as bus:`` or call `close` yourself."""

    def __init__(self, config: BusConfig | None = None) -> None:
        self.config = config if config is not None else BusConfig()
        try:
            self._session: Any = zenoh.open(self.config.to_zenoh())
        except zenoh.ZError as error:
            raise BusError(f"cannot open the bus with {self.config}: {error}") from None
        self._declared: list[_Undeclarable] = []
        self._lock = threading.Lock()
        self._closed = False

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Withdraw tokens, undeclare subscribers and publishers, close the session. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            declared, self._declared = self._declared, []
        tokens_first = sorted(declared, key=lambda d: not isinstance(d, AliveToken))
        for entity in tokens_first:
            try:
                entity.undeclare()
            except zenoh.ZError as error:
                logger.warning("bus close: undeclaring %r failed: %s", entity, error)
        self._session.close()

    def _keep(self, entity: _Undeclarable) -> None:
        with self._lock:
            if self._closed:
                entity.undeclare()
                raise BusError("the bus is closed")
            self._declared.append(entity)

    def _require_open(self) -> None:
        if self._closed:
            raise BusError("the bus is closed")

    def publisher(self, key: str, kind: type[M]) -> Publisher[M]:
        """A publisher of `kind` messages on the concrete key `key`."""
        self._require_open()
        _check_key_expr(key, concrete=True)
        raw = self._session.declare_publisher(key, encoding=ENCODING)
        publisher = Publisher(key, kind, raw)
        self._keep(publisher)
        return publisher

    def subscribe(
        self,
        key: str,
        kind: type[M],
        on_message: Callable[[M], None],
        on_reject: Callable[[MessageError], None] | None = None,
    ) -> Subscription[M]:
        """Deliver each valid `kind` message on `key` (wildcards allowed) to `on_message`.
        Malformed samples are logged, counted and passed to `on_reject`, never to `on_message`."""
        self._require_open()
        _check_key_expr(key, concrete=False)
        subscription = Subscription(key, kind, on_message, on_reject)
        subscription._subscriber = self._session.declare_subscriber(key, subscription._handle)
        self._keep(subscription)
        return subscription

    def subscribe_keyed(
        self,
        key: str,
        kind: type[M],
        on_message: Callable[[str, M], None],
        on_reject: Callable[[MessageError], None] | None = None,
    ) -> Subscription[M]:
        """As `subscribe`, but `on_message(key, message)` also gets each sample's own key: for
        recorders and viewers listening to many devices through one wildcard."""
        self._require_open()
        _check_key_expr(key, concrete=False)
        subscription = Subscription(key, kind, lambda _m: None, on_reject, on_message)
        subscription._subscriber = self._session.declare_subscriber(key, subscription._handle)
        self._keep(subscription)
        return subscription

    def declare_alive(self, cell: str, device: str) -> AliveToken:
        """Announce `device` of `cell` as alive until the token is withdrawn."""
        self._require_open()
        token_key = device_key(cell, device)
        token = AliveToken(token_key, self._session.liveliness().declare_token(token_key))
        self._keep(token)
        return token

    def watch_devices(
        self, cell: str, on_change: Callable[[DeviceEvent], None] | None = None
    ) -> DeviceWatcher:
        """Track the devices of `cell` (those already up are reported at once)."""
        self._require_open()
        watcher = DeviceWatcher(cell, on_change)
        watcher._subscriber = self._session.liveliness().declare_subscriber(
            devices_of(cell), watcher._handle, history=True
        )
        self._keep(watcher)
        return watcher
