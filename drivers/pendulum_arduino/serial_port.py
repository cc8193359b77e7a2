"""A raw serial port on a POSIX tty, reading whole lines (the drivers' shared raw 8N1 setup,
`drivers.serial_tty`)."""

from __future__ import annotations

import os
import select

from drivers import serial_tty

from .errors import PendulumArduinoError

MAX_LINE = 256  # [bytes] a log line is about 80; longer without an LF is garbage


class LinePort:
    def __init__(self, path: str, baud: int) -> None:
        self.path = path
        try:
            self._fd: int | None = serial_tty.open_raw(path, baud)
        except serial_tty.NotATtyError as error:
            raise PendulumArduinoError(str(error)) from None
        except serial_tty.UnsupportedBaudError as error:
            raise PendulumArduinoError(f"serial port {path!r}: {error}") from None
        except OSError as e:
            raise PendulumArduinoError(f"cannot open serial port {path!r}: {e.strerror}") from e
        self._buffer = bytearray()

    def _require_fd(self) -> int:
        if self._fd is None:
            raise PendulumArduinoError(f"serial port {self.path!r} is closed")
        return self._fd

    def write_line(self, text: str) -> None:
        data = memoryview((text + "\n").encode("ascii"))
        fd = self._require_fd()
        while data:
            try:
                n = os.write(fd, data)
            except BlockingIOError:
                select.select([], [fd], [], 0.1)
                continue
            except OSError as e:
                raise PendulumArduinoError(f"write to {self.path!r} failed: {e.strerror}") from e
            data = data[n:]

    def read_lines(self, timeout: float) -> list[str]:
        """Whole lines that have arrived (CR LF stripped), waiting up to `timeout` [s]."""
        fd = self._require_fd()
        ready, _, _ = select.select([fd], [], [], timeout)
        if ready:
            try:
                chunk = os.read(fd, 65536)
            except BlockingIOError:
                chunk = b""
            except OSError as e:
                raise PendulumArduinoError(f"serial port {self.path!r} hung up") from e
            self._buffer += chunk
        lines = []
        while (end := self._buffer.find(b"\n")) >= 0:
            raw = bytes(self._buffer[:end]).rstrip(b"\r")
            del self._buffer[: end + 1]
            lines.append(raw.decode("ascii", "replace"))
        if len(self._buffer) > MAX_LINE:  # no LF: not the rig's; the driver rejects it by name
            lines.append(bytes(self._buffer[:40]).decode("ascii", "replace") + "…")
            self._buffer.clear()
        return lines

    def close(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)
