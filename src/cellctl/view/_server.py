"""The viewer's HTTP and websocket server, on its own: `serve` imports viser and nothing of
cellctl's heavier layers, so a command can have the page loading while it reads its cell."""

from __future__ import annotations

import errno
import socket
import threading
import time

import viser

from cellctl.errors import ConfigError

DEFAULT_PORT = 8080
DEFAULT_HOST = "127.0.0.1"  # the page can stop the robot: loopback unless asked otherwise
CAMERA_POSITION = (0.62, -0.62, 0.45)  # [m] in B: the arm and the palette in view
CAMERA_LOOK_AT = (0.24, 0.0, 0.12)  # [m]
POLL_S = 0.05  # [s] how often a wait for the first page looks for it


def serve(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT) -> viser.ViserServer:
    """A viser server at http://host:port with the cell's camera; the scene comes later (a
    page that loads first is sent it as it is added). Stop it, or hand it to `start_viewer`.

    A port that is taken, a host this machine cannot serve on, or a port out of range is a
    ConfigError naming host and port (port 0: any free port)."""
    check_bindable(host, port)
    try:
        server = viser.ViserServer(host=host, port=port, label="cellctl", verbose=False)
    except OSError as error:
        raise ConfigError(f"viewer: cannot serve on {host}:{port}: {error.strerror}") from None
    if port != 0 and server.get_port() != port:  # taken between the check and viser's bind
        server.stop()
        raise ConfigError(f"viewer: cannot serve on {host}:{port}: {PORT_IN_USE}")
    camera = server.initial_camera
    camera.position = CAMERA_POSITION
    camera.look_at = CAMERA_LOOK_AT
    camera.up = (0.0, 0.0, 1.0)
    return server


PORT_IN_USE = "the port is in use (another viewer, or another cell's?)"


def check_bindable(host: str, port: int) -> None:
    """Refuse a host and port the viewer cannot serve on, by binding them once. viser reports
    none of these itself: on a port that is taken it silently serves on the next free one (the
    usual address would then show another cell's page, and its E-STOP stop that cell); on a
    host it cannot bind, it tries 1000 ports and then never signals that it is up; a port out
    of range kills its server thread. The command waited forever in the last two cases."""
    where = f"viewer: cannot serve on {host}:{port}"
    if not 0 <= port <= 65535:
        raise ConfigError(f"{where}: a port is 1 to 65535 (or 0: any free one)")
    try:
        addresses = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (OSError, UnicodeError) as error:
        raise ConfigError(
            f"{where}: {host!r} is not an address or a known host name ({error})"
        ) from None
    for family, kind, proto, _, address in addresses:
        with socket.socket(family, kind, proto) as probe:
            # As asyncio's server binds: a port left in TIME_WAIT is free, one listened on is not.
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if family == socket.AF_INET6:
                probe.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
            try:
                probe.bind(address)
            except OSError as error:
                reason = PORT_IN_USE if error.errno == errno.EADDRINUSE else error.strerror
                if error.errno == errno.EADDRNOTAVAIL:
                    reason = f"{error.strerror} ({host} is not an address of this machine)"
                raise ConfigError(f"{where}: {reason}") from None


class FirstPage:
    """When the first page connected to `server`, on the monotonic clock: so that a command
    can hold its heavy start until the page has drawn itself. viser counts a page connected
    once its 3-D view has sent its first camera message, after the websocket opened."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.at: float | None = None  # [s] the first connection, or None
        server.on_client_connect(self._on_connect)  # a page already connected counts too

    def _on_connect(self, _client: object) -> None:
        if self.at is None:
            self.at = time.monotonic()

    def hold(
        self, since: float, wait_s: float, settle_s: float, stop: threading.Event
    ) -> float | None:
        """Wait until `settle_s` after the first page connected, if one connects within
        `wait_s` of `since` [s, monotonic]; else until `since + wait_s`. `stop` ends the wait
        at once. The first connection's time [s, monotonic], or None."""
        deadline = since + wait_s
        while self.at is None:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0 or stop.is_set():
                return None
            stop.wait(min(remaining, POLL_S))  # the settle counts from `at`: no time is lost
        stop.wait(max(self.at + settle_s - time.monotonic(), 0.0))
        return self.at
