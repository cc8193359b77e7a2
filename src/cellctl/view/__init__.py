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

from cellctl.view._picture import DeviceRow, Picture
from cellctl.view._scene import ARM_RGB
from cellctl.view._viewer import (
    DEFAULT_HOST,
    DEFAULT_PORT,
    DEFAULT_RATE_HZ,
    VIEWER_DEVICE,
    Viewer,
    ViewerStats,
    mesh_peer,
    start_replay,
    start_viewer,
)

__all__ = [
    "ARM_RGB",
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "DEFAULT_RATE_HZ",
    "VIEWER_DEVICE",
    "DeviceRow",
    "Picture",
    "Viewer",
    "ViewerStats",
    "mesh_peer",
    "start_replay",
    "start_viewer",
]
