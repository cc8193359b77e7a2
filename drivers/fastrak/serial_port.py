"""A raw 8N1 serial port on a POSIX tty, with os and termios only (the raw setup is the drivers'
shared `drivers.serial_tty`; pyserial is not a cellctl dependency)."""

from __future__ import annotations

import errno
import os
import select
import termios

from drivers import serial_tty

from .errors import FastrakConfigError, FastrakError


def make_raw(fd: int, baud: int) -> None:
    """`drivers.serial_tty.make_raw`, an unknown baud rate a FastrakConfigError."""
    try:
        serial_tty.make_raw(fd, baud)
    except serial_tty.UnsupportedBaudError as error:
        raise FastrakConfigError(str(error)) from None


class SerialPort:
    """An open tty. Reads wait with select; every OS failure becomes a FastrakError naming
    the port."""

    def __init__(self, path: str, baud: int) -> None:
        self.path = path
        try:
            self._fd: int | None = serial_tty.open_raw(path, baud)
        except serial_tty.NotATtyError as error:
            raise FastrakError(str(error)) from None
        except serial_tty.UnsupportedBaudError as error:
            raise FastrakConfigError(str(error)) from None
        except OSError as e:
            raise FastrakError(f"cannot open serial port {path!r}: {e.strerror}") from e

    @property
    def is_open(self) -> bool:
        return self._fd is not None

    def _require_fd(self) -> int:
        if self._fd is None:
            raise FastrakError(f"serial port {self.path!r} is closed")
        return self._fd

    def write(self, data: bytes) -> None:
        """Write all of `data`, waiting for room in the output queue if need be."""
        fd = self._require_fd()
        view = memoryview(data)
        while view:
            try:
                n = os.write(fd, view)
            except BlockingIOError:
                select.select([], [fd], [], 0.1)
                continue
            except OSError as e:
                raise FastrakError(f"write to {self.path!r} failed: {e.strerror}") from e
            view = view[n:]

    def read(self, timeout: float) -> bytes:
        """What has arrived, waiting up to `timeout` [s] for something; b"" if nothing came.

        Raises FastrakError when the far end hung up (EOF or EIO on a pseudo-terminal)."""
        fd = self._require_fd()
        ready, _, _ = select.select([fd], [], [], timeout)
        if not ready:
            return b""
        try:
            data = os.read(fd, 4096)
        except BlockingIOError:
            return b""
        except OSError as e:
            if e.errno == errno.EIO:
                raise FastrakError(f"serial port {self.path!r} hung up") from e
            raise FastrakError(f"read from {self.path!r} failed: {e.strerror}") from e
        if not data:
            raise FastrakError(f"serial port {self.path!r} hung up")
        return data

    def drain(self) -> None:
        """Wait until everything written has been sent."""
        try:
            termios.tcdrain(self._require_fd())
        except termios.error as e:
            raise FastrakError(f"drain of {self.path!r} failed: {e}") from e

    def discard_input(self) -> None:
        """Drop whatever has arrived and not been read."""
        try:
            termios.tcflush(self._require_fd(), termios.TCIFLUSH)
        except termios.error as e:
            raise FastrakError(f"flush of {self.path!r} failed: {e}") from e

    def close(self) -> None:
        """Close the port; closing a closed port does nothing."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)
