"""Free loopback ports, and a listening bus session, for tests that start real processes."""

from __future__ import annotations

import socket
from collections.abc import Iterator
from contextlib import contextmanager

from cellctl.bus import Bus, BusConfig, BusError


def free_port_block(n: int = 4) -> int:
    """A base port with `n` consecutive free ports after it."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            base = s.getsockname()[1]
        if base + n > 65000:
            continue
        try:
            sockets = []
            for p in range(base, base + n):
                t = socket.socket()
                sockets.append(t)
                t.bind(("127.0.0.1", p))
            return base
        except OSError:
            continue
        finally:
            for t in sockets:
                t.close()
    raise RuntimeError("no block of free ports")


@contextmanager
def listening_bus(attempts: int = 5) -> Iterator[tuple[Bus, int]]:
    """The test's own session, listening on a free loopback port (retried if one is taken)."""
    for _attempt in range(attempts):
        port = free_port_block(1)
        try:
            bus = Bus(BusConfig.listener(port))
        except BusError:
            continue
        with bus:
            yield bus, port
        return
    raise RuntimeError(f"no free loopback port after {attempts} attempts")
