"""Free loopback ports for tests that start a cell's processes."""

from __future__ import annotations

import socket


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
