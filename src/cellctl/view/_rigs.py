"""The rigs beside the robot — the juggler and the pendulum — drawn from their `rig_state`.

A rig publishes named values (`RigState`); the viewer knows a rig by the names it publishes,
not by its device name, so a renamed rig is still drawn. Each rig sits at its own place in
the robot base B (`RIG_ORIGINS`, beside the arm's table, facing it) and draws in its own frame:

- juggler (names with ``ball_x``): the pan column, the arm from its tilt pivot (``pivot_*``,
  else the column's top) to the cradle (``cradle_*``), the cradle's 0.1016 m ring, the ball
  (``ball_*``) and, while it flies (``in_flight`` > 0.5), its predicted landing point
  (``landing_*``); positions in the rig frame, z up, the pan axis through its origin.
- pendulum (names with ``theta``): the rail along x, the cart at ``x`` and the pendulum at
  ``theta`` (from upright, π hanging; `cellctl.control.pendulum_campaign.RIG_STATE_NAMES`),
  ``rail_length`` and ``pole_length`` when published; the active controller
  (``controller_index``: off, swinging up, stabilising; with the trial's method) in the panel.

Nothing is drawn for a rig until its first state arrives.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import viser

RIG_ORIGINS = {  # [m] where each rig's frame sits in B
    "juggler": (0.0, 1.1, 0.0),
    "pendulum": (0.0, -0.9, 0.3),
}
CRADLE_DIAMETER = 0.1016  # [m] the juggler report's cradle
BALL_RADIUS = 0.02  # [m] drawn size
RAIL_LENGTH = 1.0  # [m] drawn when the rig does not say
POLE_LENGTH = 0.3  # [m] drawn when the rig does not say
RIG_RGB = (60, 140, 200)
BALL_RGB = (230, 200, 30)
LANDING_RGB = (220, 30, 30)
RAIL_RGB = (120, 124, 132)
CART_RGB = (60, 140, 200)
POLE_RGB = (232, 118, 26)


def rig_kind(values: Mapping[str, float]) -> str | None:
    """Which rig publishes these names (None: one the viewer cannot draw)."""
    if "ball_x" in values:
        return "juggler"
    if "theta" in values and "x" in values:
        return "pendulum"
    return None


def _point(values: Mapping[str, float], prefix: str) -> np.ndarray | None:
    names = (f"{prefix}_x", f"{prefix}_y", f"{prefix}_z")
    if not all(n in values for n in names):
        return None
    return np.array([values[n] for n in names])


def _segment(scene: Any, name: str, rgb: tuple[int, int, int], width: float) -> Any:
    return scene.add_line_segments(
        name, points=np.zeros((1, 2, 3)), colors=rgb, thickness=width, thickness_units="screen"
    )


class JugglerDrawing:
    def __init__(self, server: viser.ViserServer, root: str) -> None:
        scene = server.scene
        self._scene = scene
        scene.add_cylinder(
            f"{root}/column",
            radius=0.03,
            height=0.5,
            color=RAIL_RGB,
            position=(0.0, 0.0, 0.25),
            cast_shadow=False,
            receive_shadow=False,
        )
        self.arm = _segment(scene, f"{root}/arm", RIG_RGB, 6.0)
        self.cradle = scene.add_cylinder(
            f"{root}/cradle",
            radius=CRADLE_DIAMETER / 2,
            height=0.005,
            color=RIG_RGB,
            cast_shadow=False,
            receive_shadow=False,
        )
        self.ball = scene.add_icosphere(
            f"{root}/ball",
            radius=BALL_RADIUS,
            color=BALL_RGB,
            cast_shadow=False,
            receive_shadow=False,
        )
        self.landing = scene.add_cylinder(
            f"{root}/landing",
            radius=CRADLE_DIAMETER / 2,
            height=0.002,
            color=LANDING_RGB,
            visible=False,
            cast_shadow=False,
            receive_shadow=False,
        )

    def apply(self, values: Mapping[str, float]) -> None:
        cradle, ball = _point(values, "cradle"), _point(values, "ball")
        pivot = _point(values, "pivot")
        if cradle is not None:
            start = pivot if pivot is not None else np.array([0.0, 0.0, 0.5])
            self.arm.points = np.array([[start, cradle]])
            self.cradle.position = cradle
        if ball is not None:
            self.ball.position = ball
        landing = _point(values, "landing")
        flying = values.get("in_flight", 0.0) > 0.5
        if landing is not None and flying:
            self.landing.position = landing
        self.landing.visible = landing is not None and flying


class PendulumDrawing:
    def __init__(self, server: viser.ViserServer, root: str) -> None:
        scene = server.scene
        self.rail = _segment(scene, f"{root}/rail", RAIL_RGB, 4.0)
        self.cart = scene.add_box(
            f"{root}/cart",
            dimensions=(0.08, 0.05, 0.04),
            color=CART_RGB,
            cast_shadow=False,
            receive_shadow=False,
        )
        self.pole = _segment(scene, f"{root}/pole", POLE_RGB, 6.0)
        self.tip = scene.add_icosphere(
            f"{root}/tip",
            radius=0.02,
            color=POLE_RGB,
            cast_shadow=False,
            receive_shadow=False,
        )
        self._rail_drawn = -1.0

    def apply(self, values: Mapping[str, float]) -> None:
        rail = float(values.get("rail_length", RAIL_LENGTH))
        if rail != self._rail_drawn:
            self.rail.points = np.array([[[-rail / 2, 0.0, 0.0], [rail / 2, 0.0, 0.0]]])
            self._rail_drawn = rail
        cart = np.array([values["x"], 0.0, 0.0])
        theta, length = values["theta"], float(values.get("pole_length", POLE_LENGTH))
        tip = cart + length * np.array([np.sin(theta), 0.0, np.cos(theta)])
        self.cart.position = cart
        self.pole.points = np.array([[cart, tip]])
        self.tip.position = tip


class RigScene:
    """Every rig's drawing, made when its first state arrives."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self._drawings: dict[str, JugglerDrawing | PendulumDrawing] = {}

    @property
    def drawn(self) -> tuple[str, ...]:
        return tuple(self._drawings)

    def apply(self, rigs: Mapping[str, Mapping[str, float]]) -> None:
        """Move each rig to its newest values (call inside the scene's atomic update)."""
        for device, values in rigs.items():
            drawing = self._drawings.get(device)
            if drawing is None:
                kind = rig_kind(values)
                if kind is None:
                    continue
                root = f"/rigs/{device}"
                self.server.scene.add_frame(
                    root, show_axes=True, axes_length=0.1, position=RIG_ORIGINS[kind]
                )
                drawing = (JugglerDrawing if kind == "juggler" else PendulumDrawing)(
                    self.server, root
                )
                self._drawings[device] = drawing
            drawing.apply(values)


CONTROLLERS = ("off", "swinging up", "stabilising")  # the pendulum's controller_index


def _pendulum_controller(values: Mapping[str, float]) -> str:
    from cellctl.control.pendulum_campaign import STABILISER_METHODS, SWING_UP_METHODS

    index = int(values.get("controller_index", 0.0))
    mode = CONTROLLERS[index] if 0 <= index < len(CONTROLLERS) else f"controller {index}"
    methods = {1: ("swing_up_index", SWING_UP_METHODS), 2: ("stabiliser_index", STABILISER_METHODS)}
    if index in methods and methods[index][0] in values:
        name, known = methods[index]
        k = int(values[name])
        mode += f" ({known[k] if 0 <= k < len(known) else k})"
    return mode


def rig_line(device: str, values: Mapping[str, float]) -> str:
    """The panel's line for one rig: its simulated time, the active controller (pendulum) and
    a few readings."""
    parts = []
    if rig_kind(values) == "pendulum":
        parts.append(_pendulum_controller(values))
    parts += [
        f"{name} {value:.3g}"
        for name, value in values.items()
        if name in ("t", "throws", "caught", "x", "theta", "in_flight", "tip_mass")
    ]
    return f"**{device}:** {', '.join(parts)}"
