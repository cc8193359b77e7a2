"""The bus: key expressions, messages and their codec, sessions, liveliness and watchdogs.

The only package that imports zenoh. Keys are ``cellctl/<cell>/<device>/<stream>``; every
message carries ``stamp`` (when its data was sampled, cell monotonic clock); a malformed payload
is rejected with a logged reason naming the key and the field and never reaches a controller.
"""

from cellctl.bus.clock import now
from cellctl.bus.codec import decode, encode
from cellctl.bus.config import BusConfig
from cellctl.bus.errors import BusError, MessageError
from cellctl.bus.keys import KeyParts, device_key, devices_of, key, parse_key
from cellctl.bus.messages import (
    Command,
    EStop,
    JointState,
    Message,
    PoseSample,
    RobotMode,
    Status,
    TaskPoint,
    message_type,
    message_types,
)
from cellctl.bus.session import (
    AliveToken,
    Bus,
    DeviceEvent,
    DeviceWatcher,
    Publisher,
    Subscription,
)
from cellctl.bus.shutdown import stop_on_signals
from cellctl.bus.watchdog import Health, StreamWatchdog, WatchdogMonitor

__all__ = [
    "AliveToken",
    "Bus",
    "BusConfig",
    "BusError",
    "Command",
    "DeviceEvent",
    "DeviceWatcher",
    "EStop",
    "Health",
    "JointState",
    "KeyParts",
    "Message",
    "MessageError",
    "PoseSample",
    "Publisher",
    "RobotMode",
    "Status",
    "StreamWatchdog",
    "Subscription",
    "TaskPoint",
    "WatchdogMonitor",
    "decode",
    "device_key",
    "devices_of",
    "encode",
    "key",
    "message_type",
    "message_types",
    "now",
    "parse_key",
    "stop_on_signals",
]
