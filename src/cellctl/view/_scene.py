"""The 3-D scene: the arm, the palette with its task path and ink, the tracker's frames.

The scene's world frame is the robot base B (z up). Node names nest as frames do, so each pose
is set once, in its parent: the joint frames ``/arm/f1/f2/…`` carry X_{i−1,i}(θ_i); the
palette ``/palette`` carries X_BP and its children (the board, the task path, the ink, the
reference point) are written in P.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import viser

from cellctl.geometry import Array
from cellctl.kinematics import ArmDescription
from cellctl.view._arm_model import arm_meshes, arm_solids, joint_transforms, wxyz
from cellctl.view._ink import InkTrace, segments
from cellctl.view._mesh import Mesh, read_mesh
from cellctl.view._picture import Picture
from cellctl.view._rigs import RigScene

ARM_RGB = (232, 118, 26)  # the links: the pixel tests look for this orange
JOINT_RGB = (70, 72, 80)
COLUMN_RGB = (120, 124, 132)
TOOL_RGB = (20, 20, 20)
BOARD_RGB = (205, 214, 222)
ESTIMATE_RGB = (40, 120, 230)
PATH_RGB = (60, 170, 90)
INK_RGB = (25, 30, 110)
REFERENCE_RGB = (220, 30, 30)
SOURCE_RGB = (150, 60, 170)
RECEIVER_RGB = (200, 120, 210)
BOARD_MARGIN = 0.03  # [m] the board reaches this far past the task's drawing
BOARD_MIN = 0.12  # [m] smallest board side
BOARD_THICKNESS = 0.006  # [m] under P's plane z = 0
INK_LIFT = 0.0005  # [m] ink and path drawn this far above the board (no z-fighting)
INK_CHUNK = 400  # points per ink node: only the newest node is resent as the ink grows
LIFT = np.array([0.0, 0.0, INK_LIFT])
FRAME_AXES = 0.06  # [m] axis length of the shown frames


def _pose(node: Any, X: Array) -> None:
    node.wxyz = wxyz(X[:3, :3])
    node.position = X[:3, 3]


class CellScene:
    """The scene nodes and how a `Picture` moves them. Call from one thread only."""

    def __init__(
        self,
        server: viser.ViserServer,
        description: ArmDescription,
        *,
        task_strokes: list[Array] | None = None,
        X_BW: Array | None = None,
        X_BS: Array | None = None,
        arm: bool = True,
    ) -> None:
        """`arm` False: a cell of rigs only; the arm is not drawn."""
        self.server = server
        self.description = description
        self.X_BS = X_BS
        scene = server.scene
        scene.set_up_direction("+z")
        # No shadows: they double the browser's rendering work for nothing a person needs here
        # (and on a machine without a GPU the browser's renderer competes with the servo).
        scene.configure_default_lights(cast_shadow=False)
        # No environment map either: prefiltering its HDR image was most of the first frame's
        # time in a browser without a GPU (7 s → 1.4 s from the page's load to the arm drawn,
        # headless chromium on SwiftShader).
        scene.configure_environment_map(None)
        # In its place, for a light's price (no shader more; the page's arm came as soon):
        # light from the whole sky, so that the faces the default lights miss are not black.
        scene.add_light_hemisphere(
            "/sky",
            sky_color=(255, 255, 255),
            ground_color=(120, 120, 120),
            intensity=2.0,
            position=(0, 0, 1),
        )
        scene.add_grid("/floor", width=1.2, height=1.2, cell_size=0.1, position=(0.2, 0.0, 0.0))
        scene.add_frame("/B", axes_length=0.1, axes_radius=0.003)
        if X_BW is not None:
            _pose(scene.add_frame("/W", axes_length=FRAME_AXES, axes_radius=0.002), X_BW)
        self._arm_frames = self._add_arm(description) if arm else []
        self.rigs = RigScene(server)
        self._add_palette(task_strokes or [])
        self.estimate = scene.add_frame(
            "/palette_estimate", axes_length=FRAME_AXES, axes_radius=0.002, visible=False
        )
        w, h = self._board
        scene.add_box(
            "/palette_estimate/outline",
            color=ESTIMATE_RGB,
            dimensions=(w, h, BOARD_THICKNESS),
            wireframe=True,
            position=(*self._board_centre, -BOARD_THICKNESS / 2),
            cast_shadow=False,
            receive_shadow=False,
        )
        self.source = scene.add_frame(
            "/S", axes_length=FRAME_AXES, axes_radius=0.002, visible=X_BS is not None
        )
        scene.add_box(
            "/S/body",
            color=SOURCE_RGB,
            dimensions=(0.04, 0.04, 0.04),
            cast_shadow=False,
            receive_shadow=False,
        )
        if X_BS is not None:
            _pose(self.source, X_BS)
        self.receiver = scene.add_frame(
            "/S/R", axes_length=FRAME_AXES, axes_radius=0.002, visible=False
        )
        scene.add_box(
            "/S/R/body",
            color=RECEIVER_RGB,
            dimensions=(0.02, 0.02, 0.012),
            cast_shadow=False,
            receive_shadow=False,
        )
        self._ink_nodes: list[Any] = []
        self._ink_start = 0  # first ink point of the open node; those before are sealed
        self._ink_open = False  # the newest ink node still grows
        self._ink_drawn = 0  # ink points sent
        self._ink_resets = 0
        self.estimate_shown = True
        self.receiver_shown = True
        self.updates = 0  # pictures applied

    # -- building ------------------------------------------------------------------------------

    def _add_arm(self, description: ArmDescription) -> list[Any]:
        scene = self.server.scene
        frames: list[Any] = []
        name = "/arm"
        scene.add_frame(name, show_axes=False)
        for i in range(len(description.joints)):
            name += f"/f{i + 1}"
            frames.append(
                scene.add_frame(name, show_axes=False, axes_length=FRAME_AXES, axes_radius=0.003)
            )
        colours = {"link": ARM_RGB, "joint": JOINT_RGB, "column": COLUMN_RGB, "tool": TOOL_RGB}
        for k, solid in enumerate(arm_solids(description)):
            parent = "/arm" + "".join(f"/f{i + 1}" for i in range(solid.frame))
            node = f"{parent}/{solid.role}{k}"
            if solid.kind == "sphere":
                scene.add_icosphere(
                    node,
                    radius=solid.radius,
                    color=colours[solid.role],
                    position=solid.position,
                    cast_shadow=False,
                    receive_shadow=False,
                )
            else:
                scene.add_cylinder(
                    node,
                    radius=solid.radius,
                    height=solid.length,
                    color=colours[solid.role],
                    position=solid.position,
                    wxyz=solid.wxyz,
                    cast_shadow=False,
                    receive_shadow=False,
                )
        meshes: dict[Path, Mesh] = {}  # each file read once, however many bodies name it
        for k, part in enumerate(arm_meshes(description)):
            parent = "/arm" + "".join(f"/f{i + 1}" for i in range(part.frame))
            if part.mesh not in meshes:
                meshes[part.mesh] = read_mesh(part.mesh)
            vertices, faces = meshes[part.mesh]
            scene.add_mesh_simple(
                f"{parent}/{part.role}_mesh{k}",
                vertices,
                faces,
                color=part.color or colours[part.role],
                flat_shading=True,  # a CAD part's faces are flat; STL carries no smoothing
                scale=part.scale,
                position=part.position,
                wxyz=part.wxyz,
                cast_shadow=False,
                receive_shadow=False,
            )
        self._pose_arm(np.zeros(len(frames)), frames)
        return frames

    def _add_palette(self, strokes: list[Array]) -> None:
        scene = self.server.scene
        drawn = np.vstack(strokes) if strokes else np.zeros((1, 3))
        low, high = drawn[:, :2].min(axis=0), drawn[:, :2].max(axis=0)
        size = np.maximum(high - low + 2 * BOARD_MARGIN, BOARD_MIN)
        self._board = (float(size[0]), float(size[1]))
        self._board_centre = (float(low[0] + high[0]) / 2, float(low[1] + high[1]) / 2)
        self.palette = scene.add_frame(
            "/palette", axes_length=FRAME_AXES, axes_radius=0.002, visible=False
        )
        scene.add_box(
            "/palette/board",
            color=BOARD_RGB,
            dimensions=(*self._board, BOARD_THICKNESS),
            position=(*self._board_centre, -BOARD_THICKNESS / 2),
            cast_shadow=False,
            receive_shadow=False,
        )
        path = [np.stack([s[:-1], s[1:]], axis=1) for s in strokes if len(s) > 1]
        self.path = scene.add_line_segments(
            "/palette/path",
            points=(np.vstack(path) if path else np.zeros((1, 2, 3))) + LIFT,
            colors=PATH_RGB,
            thickness=2.0,
            thickness_units="screen",
        )
        self.reference = scene.add_icosphere(
            "/palette/reference",
            radius=0.003,
            color=REFERENCE_RGB,
            visible=False,
            cast_shadow=False,
            receive_shadow=False,
        )

    # -- showing -------------------------------------------------------------------------------

    def set_task(self, strokes: list[Array]) -> None:
        """Draw another task's path on the palette (the ink already laid stays)."""
        path = [np.stack([s[:-1], s[1:]], axis=1) for s in strokes if len(s) > 1]
        self.path.points = (np.vstack(path) if path else np.zeros((1, 2, 3))) + LIFT

    def show_joint_frames(self, shown: bool) -> None:
        for frame in self._arm_frames:
            frame.show_axes = shown

    def _pose_arm(self, q: Array, frames: list[Any] | None = None) -> None:
        frames = frames if frames is not None else self._arm_frames
        for frame, X in zip(frames, joint_transforms(self.description, q), strict=True):
            _pose(frame, X)

    def apply(self, picture: Picture, ink: InkTrace) -> None:
        """Move every node to `picture` (inside one atomic update)."""
        with self.server.atomic():
            if picture.q is not None and len(picture.q) == len(self._arm_frames):
                self._pose_arm(picture.q)
            X_BP = picture.X_BP if picture.X_BP is not None else picture.X_BP_estimate
            if X_BP is not None:
                _pose(self.palette, X_BP)
                self.palette.visible = True
            if picture.X_BP_estimate is not None:
                _pose(self.estimate, picture.X_BP_estimate)
                self.estimate.visible = self.estimate_shown
            if picture.X_SR is not None and self.X_BS is not None:
                _pose(self.receiver, picture.X_SR)
                self.receiver.visible = self.receiver_shown
            if picture.p_P is not None:
                self.reference.position = picture.p_P + LIFT
                self.reference.visible = True
            self._apply_ink(ink)
            self.rigs.apply(picture.rigs)
        self.updates += 1

    def _apply_ink(self, ink: InkTrace) -> None:
        """Draw new ink: points from `_ink_start` on go into the open node (resent as it
        grows); once it holds INK_CHUNK points it is sealed and never sent again."""
        if ink.resets != self._ink_resets:  # points were taken away: redraw from nothing
            self._ink_resets = ink.resets
            for node in self._ink_nodes:
                node.remove()
            self._ink_nodes, self._ink_start, self._ink_open, self._ink_drawn = [], 0, False, 0
        n = len(ink)
        if n == self._ink_drawn:
            return
        start = max(self._ink_start - 1, 0)  # one point of overlap: the stroke stays joined
        lines = segments(ink.points[start:n] + LIFT, ink.joined[start:n])
        if not len(lines):
            lines = np.zeros((1, 2, 3))  # nothing joined yet: one empty segment at P's origin
        if self._ink_open:
            self._ink_nodes[-1].points = lines
        else:
            self._ink_nodes.append(
                self.server.scene.add_line_segments(
                    f"/palette/ink{len(self._ink_nodes)}",
                    points=lines,
                    colors=INK_RGB,
                    thickness=3.0,
                    thickness_units="screen",
                )
            )
            self._ink_open = True
        self._ink_drawn = n
        if n - self._ink_start >= INK_CHUNK:
            self._ink_start, self._ink_open = n, False
