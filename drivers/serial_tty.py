"""A POSIX tty put in raw 8N1 mode, with os and termios only: what the serial drivers share.

pyserial is not a cellctl dependency; on POSIX it does exactly this (raw mode, 8 data bits, no
parity, one stop bit, no flow control, the baud rate), so the drivers do it themselves and run
anywhere the package does, their emulators' pseudo-terminals included. A plain module, not a
driver folder: `cellctl.devices.drivers.load_driver` lists only folders with an `__init__.py`.
"""

from __future__ import annotations

import os
import termios

from cellctl.errors import ConfigError

SPEEDS = {
    300: termios.B300,
    1200: termios.B1200,
    2400: termios.B2400,
    4800: termios.B4800,
    9600: termios.B9600,
    19200: termios.B19200,
    38400: termios.B38400,
    57600: termios.B57600,
    115200: termios.B115200,
}


class UnsupportedBaudError(ConfigError, ValueError):
    """No termios speed for the baud rate asked for; the message lists those there are."""


class NotATtyError(ConfigError, ValueError):
    """The path opened is not a terminal device."""


def open_raw(path: str, baud: int, *, hardware_flow: bool = False) -> int:
    """The file descriptor of the tty at `path`, opened non-blocking and put in raw mode
    (`make_raw`). Raises OSError (cannot open), NotATtyError, UnsupportedBaudError or
    termios.error, with the descriptor closed again: each driver names them in its own errors."""
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        if not os.isatty(fd):
            raise NotATtyError(f"{path!r} is not a serial port (not a tty)")
        make_raw(fd, baud, hardware_flow=hardware_flow)
    except BaseException:
        os.close(fd)
        raise
    return fd


def make_raw(fd: int, baud: int, *, hardware_flow: bool = False) -> None:
    """Put the tty `fd` in raw 8N1 mode at `baud`, no echo, no line editing, no flow control
    (RTS/CTS if `hardware_flow`), reads returning at once (VMIN = VTIME = 0)."""
    try:
        speed = SPEEDS[baud]
    except KeyError:
        raise UnsupportedBaudError(
            f"no termios speed for {baud} baud; choose one of {', '.join(map(str, SPEEDS))}"
        ) from None
    iflag, oflag, cflag, lflag, _, _, cc = termios.tcgetattr(fd)
    iflag &= ~(
        termios.IGNBRK | termios.BRKINT | termios.PARMRK | termios.ISTRIP | termios.INLCR
        | termios.IGNCR | termios.ICRNL | termios.IXON | termios.IXOFF | termios.IXANY
    )  # fmt: skip
    oflag &= ~termios.OPOST
    cflag &= ~(termios.CSIZE | termios.PARENB | termios.CSTOPB | termios.CRTSCTS)
    cflag |= termios.CS8 | termios.CREAD | termios.CLOCAL
    if hardware_flow:
        cflag |= termios.CRTSCTS
    lflag &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG | termios.IEXTEN)
    cc = list(cc)
    cc[termios.VMIN] = 0
    cc[termios.VTIME] = 0
    termios.tcsetattr(fd, termios.TCSANOW, [iflag, oflag, cflag, lflag, speed, speed, cc])
