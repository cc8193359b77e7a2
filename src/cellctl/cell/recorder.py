"""Records every stream of a cell from the bus into one MCAP file while the cell runs.

One keyed subscription per stream name of the catalogue (`cellctl.devices.streams`) through a
wildcard on the device, so a device the recorder has never heard of is recorded too. Messages
are written as they arrive, from zenoh's subscriber threads, under the writer's lock; the file is
closed (and readable) whatever ends the run.
"""

from __future__ import annotations

import threading
from collections import Counter
from pathlib import Path

from cellctl.bus.messages import Message
from cellctl.bus.session import Bus
from cellctl.devices.streams import STREAM_KINDS
from cellctl.recording import RecordingWriter


class CellRecorder:
    def __init__(self, bus: Bus, cell: str, path: Path) -> None:
        self.path = path
        self.counts: Counter[str] = Counter()
        self._lock = threading.Lock()
        self._writer = RecordingWriter(path)
        self._open = True
        self._subscriptions = [
            bus.subscribe_keyed(f"cellctl/{cell}/*/{stream}", kind, self._on_message)
            for stream, kind in STREAM_KINDS.items()
        ]

    def _on_message(self, topic: str, message: Message) -> None:
        with self._lock:
            if not self._open:
                return
            self._writer.write_message(topic, message)
            self.counts[topic] += 1

    @property
    def rejected(self) -> int:
        return sum(s.rejected for s in self._subscriptions)

    def close(self) -> None:
        for subscription in self._subscriptions:
            subscription.undeclare()
        with self._lock:
            self._open = False
            self._writer.close()
