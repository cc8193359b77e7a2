"""The cell viewer in the browser (viser): watch, steer, stop and replay a cell.

The only package that imports viser. It reads the bus and the pure layers; the daemon and the
CLI start it:

    viewer = start_viewer(BusConfig(connect=endpoints), "fixtureless", X_BW=X_BW, task=task)
    print(viewer.url)            # http://localhost:8080
    ...
    viewer.close()

    replay = start_replay("runs/fixtureless-calibrated.mcap", X_BW=X_BW, task=task)

Frames: the scene's world is the robot base B (z up); the palette's true pose is X_BW · X_WP
(the plotter's `palette` stream), the estimate the robot's `palette_estimate` (X_BP̂); the task
path and the ink are drawn in the palette frame P.
"""

# Its names are imported when first used (PEP 562): `serve` alone imports only viser, so that
# `cellctl run --view` can have the page loading while it reads the cell (≈ 0.2 s sooner).
from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from cellctl.view._picture import DeviceRow, Picture
    from cellctl.view._scene import ARM_RGB
    from cellctl.view._server import DEFAULT_HOST, DEFAULT_PORT, FirstPage, serve
    from cellctl.view._viewer import (
        DEFAULT_RATE_HZ,
        VIEWER_DEVICE,
        Viewer,
        ViewerStats,
        mesh_peer,
        start_replay,
        start_viewer,
    )

_MODULES = {
    "ARM_RGB": "_scene",
    "DEFAULT_HOST": "_server",
    "DEFAULT_PORT": "_server",
    "DEFAULT_RATE_HZ": "_viewer",
    "VIEWER_DEVICE": "_viewer",
    "DeviceRow": "_picture",
    "FirstPage": "_server",
    "Picture": "_picture",
    "Viewer": "_viewer",
    "ViewerStats": "_viewer",
    "mesh_peer": "_viewer",
    "serve": "_server",
    "start_replay": "_viewer",
    "start_viewer": "_viewer",
}
__all__ = [
    "ARM_RGB",
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "DEFAULT_RATE_HZ",
    "VIEWER_DEVICE",
    "DeviceRow",
    "FirstPage",
    "Picture",
    "Viewer",
    "ViewerStats",
    "mesh_peer",
    "serve",
    "start_replay",
    "start_viewer",
]


def __getattr__(name: str) -> Any:
    module = _MODULES.get(name)
    if module is None:
        raise AttributeError(f"module 'cellctl.view' has no attribute {name!r}")
    value = getattr(import_module(f"cellctl.view.{module}"), name)
    globals()[name] = value
    return value
