"""The viewer's HTTP and websocket server, on its own: `serve` imports viser and nothing of
cellctl's heavier layers, so a command can have the page loading while it reads its cell."""

from __future__ import annotations

import viser

from cellctl.errors import ConfigError

DEFAULT_PORT = 8080
DEFAULT_HOST = "127.0.0.1"  # the page can stop the robot: loopback unless asked otherwise
CAMERA_POSITION = (0.62, -0.62, 0.45)  # [m] in B: the arm and the palette in view
CAMERA_LOOK_AT = (0.24, 0.0, 0.12)  # [m]


def serve(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT) -> viser.ViserServer:
    """A viser server at http://host:port with the cell's camera; the scene comes later (a
    page that loads first is sent it as it is added). Stop it, or hand it to `start_viewer`."""
    try:
        server = viser.ViserServer(host=host, port=port, label="cellctl", verbose=False)
    except OSError as error:
        raise ConfigError(f"viewer: cannot serve on {host}:{port}: {error.strerror}") from None
    camera = server.initial_camera
    camera.position = CAMERA_POSITION
    camera.look_at = CAMERA_LOOK_AT
    camera.up = (0.0, 0.0, 1.0)
    return server
