"""The serial line to the plotter: a tty opened raw with termios, written at the line rate.

pyserial is not a dependency of cellctl, so the driver uses the tty directly (POSIX only). Writes
are paced at the baud rate — a real port sends no faster, and on a pseudo-terminal pacing keeps the
host from running ahead of the plotter, so an Xoff arrives before the next bytes leave. In Xon/Xoff
mode DC1/DC3 bytes are filtered out of what the plotter sends and hold back the next write.
"""

from __future__ import annotations

import errno
import os
import select
import termios
import time

from drivers import serial_tty

from .errors import HpglPortError, HpglResponseError, HpglTimeoutError
from .protocol import TERMINATOR, XOFF, XON

BAUD_RATES = (300, 1200, 2400, 4800, 9600, 19200, 38400)  # a Roland plotter's switch settings

_CHUNK = 16  # [byte] written between Xoff checks: below any sane Xon/Xoff threshold
_MAX_LINE = 256  # [byte] a longer answer without terminator is not a plotter's


class SerialLine:
    """A raw 8N1 tty at `baud`: RTS/CTS if `hardware_flow`, Xon/Xoff if `software_flow`."""

    def __init__(
        self, path: str, baud: int, *, hardware_flow: bool = False, software_flow: bool = False
    ) -> None:
        if baud not in BAUD_RATES:
            valid = ", ".join(str(b) for b in BAUD_RATES)
            raise HpglPortError(f"{path}: baud rate {baud} is not supported (valid: {valid})")
        self.path = path
        self.baud = baud
        self.software_flow = software_flow
        self._byte_time = 10.0 / baud  # [s] start + 8 data + stop bits
        self._rx = bytearray()
        self._held = False  # the plotter sent Xoff and no Xon since
        try:
            self._fd: int | None = serial_tty.open_raw(path, baud, hardware_flow=hardware_flow)
        except OSError as exc:
            raise HpglPortError(f"{path}: cannot open the serial port: {exc.strerror}") from exc
        except (termios.error, serial_tty.NotATtyError) as exc:
            raise HpglPortError(f"{path}: cannot configure the serial port: {exc}") from exc

    def _require_fd(self) -> int:
        if self._fd is None:
            raise HpglPortError(f"{self.path}: the serial port is closed")
        return self._fd

    @property
    def closed(self) -> bool:
        return self._fd is None

    def close(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)

    # --- receiving ---------------------------------------------------------------------------

    def _pump(self, timeout: float) -> bool:
        """Wait up to `timeout` [s] for bytes, take them in (Xon/Xoff filtered); True if any."""
        fd = self._require_fd()
        ready, _, _ = select.select([fd], [], [], max(timeout, 0.0))
        if not ready:
            return False
        try:
            data = os.read(fd, 4096)
        except BlockingIOError:
            return False
        except OSError as exc:
            raise HpglPortError(f"{self.path}: read failed: {exc.strerror}") from exc
        if self.software_flow:
            for byte in data:
                if byte == XOFF:
                    self._held = True
                elif byte == XON:
                    self._held = False
                else:
                    self._rx.append(byte)
        else:
            self._rx += data
        return bool(data)

    def discard_input(self) -> None:
        """Drop whatever the plotter sent and nobody read (a late answer to a timed-out query)."""
        while self._pump(0.0):
            pass
        self._rx.clear()

    def read_line(self, *, timeout: float, what: str) -> bytes:
        """One answer up to the output terminator (which is stripped), within `timeout` [s]."""
        deadline = time.monotonic() + timeout
        while True:
            end = self._rx.find(TERMINATOR)
            if end >= 0:
                line = bytes(self._rx[:end])
                del self._rx[: end + len(TERMINATOR)]
                return line.lstrip(b"\n")
            if len(self._rx) > _MAX_LINE:
                got = bytes(self._rx[:64])
                self._rx.clear()
                raise HpglResponseError(
                    f"{what}: {_MAX_LINE}+ bytes without the CR terminator from {self.path} "
                    f"(first bytes {got!r})"
                )
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                got = bytes(self._rx)
                self._rx.clear()
                raise HpglTimeoutError(
                    f"{what}: no answer from {self.path} within {timeout:g} s "
                    f"(received {got!r} before the deadline)"
                )
            self._pump(remaining)

    # --- sending -----------------------------------------------------------------------------

    def write(self, data: bytes, *, timeout: float, what: str, ignore_xoff: bool = False) -> None:
        """Send `data` at the line rate, holding while the plotter's Xoff is in force.

        `ignore_xoff` is for device-control sequences, which the plotter's interface takes in
        even when its buffer is full (they never enter it).
        """
        fd = self._require_fd()
        deadline = time.monotonic() + timeout
        view = memoryview(data)
        while view:
            if self.software_flow and not ignore_xoff:
                self._pump(0.0)
                while self._held:
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        raise HpglTimeoutError(
                            f"{what}: {self.path} held Xoff for {timeout:g} s "
                            f"({len(view)} of {len(data)} bytes unsent)"
                        )
                    self._pump(min(remaining, 0.05))
            try:
                sent = os.write(fd, view[:_CHUNK])
            except BlockingIOError:
                sent = 0
            except OSError as exc:
                if exc.errno == errno.EINTR:
                    continue
                raise HpglPortError(f"{self.path}: write failed: {exc.strerror}") from exc
            if sent == 0:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise HpglTimeoutError(
                        f"{what}: {self.path} accepted no bytes for {timeout:g} s "
                        f"(hardware handshake held, or the line is stuck)"
                    )
                select.select([], [fd], [], min(remaining, 0.05))
                continue
            view = view[sent:]
            time.sleep(sent * self._byte_time)
