"""The messages devices exchange: frozen dataclasses, validated when built, registered by kind.

Every message carries ``stamp`` [s]: when its data was sampled, on the cell monotonic clock
(`cellctl.bus.clock.now`), not when it was sent. Fields are validated in ``__post_init__`` (types,
lengths, finite numbers, unit quaternions), so a message that exists is well formed; decoding a
payload goes through the same constructor. Sequences are stored as tuples.

Field types a message may use: ``float``, ``bool``, ``str``, ``tuple[float, ...]`` (any length)
and ``tuple[float, float, float]`` (fixed length).
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from cellctl.bus.errors import MessageError

QUATERNION_NORM_TOL = 1e-5  # |‖q‖ − 1| allowed; float32 sensor output is within ~1e-7

_REGISTRY: dict[str, type[Message]] = {}
_FIELD_TYPES: dict[type[Message], tuple[tuple[str, Any], ...]] = {}


def _field_types(cls: type[Message]) -> tuple[tuple[str, Any], ...]:
    cached = _FIELD_TYPES.get(cls)
    if cached is None:
        hints = typing.get_type_hints(cls)
        cached = tuple((f.name, hints[f.name]) for f in dataclasses.fields(cls))
        _FIELD_TYPES[cls] = cached
    return cached


def _coerce_float(kind: str, name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise MessageError(kind, name, "is not a number", value=value)
    number = float(value)
    if not math.isfinite(number):
        raise MessageError(kind, name, "is not finite", value=value)
    return number


def _coerce(kind: str, name: str, tp: Any, value: object) -> object:
    if tp is float:
        return _coerce_float(kind, name, value)
    if tp is bool:
        if not isinstance(value, bool):
            raise MessageError(kind, name, "is not a bool (true/false)", value=value)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise MessageError(kind, name, "is not a string", value=value)
        return value
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise MessageError(kind, name, "is not a list of numbers", value=value)
        if args[-1] is not Ellipsis and len(value) != len(args):
            raise MessageError(
                kind, name, f"has {len(value)} numbers, needs {len(args)}", value=value
            )
        return tuple(_coerce_float(kind, f"{name}[{i}]", v) for i, v in enumerate(value))
    raise TypeError(f"{kind}.{name}: unsupported message field type {tp!r}")  # a schema bug


_CHECKERS: dict[type[Message], tuple[tuple[str, Callable[[object], object]], ...]] = {}


def _checker(kind: str, name: str, tp: Any) -> Callable[[object], object]:
    """`_coerce` for one field, with a fast path for values already of the stored type (a
    float that is finite, a tuple or list of finite floats of the right length); anything else
    goes through `_coerce`, which converts it or names what is wrong."""
    if tp is float:

        def check_float(value: object) -> object:
            if type(value) is float and math.isfinite(value):
                return value
            return _coerce_float(kind, name, value)

        return check_float
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        n = None if args[-1] is Ellipsis else len(args)

        def check_floats(value: object) -> object:
            # a sum is finite only if every term is (one that overflows takes the long way)
            if (
                (type(value) is tuple or type(value) is list)
                and (n is None or len(value) == n)
                and all(type(v) is float for v in value)
                and math.isfinite(sum(value))
            ):
                return tuple(value)
            return _coerce(kind, name, tp, value)

        return check_floats
    if tp is str or tp is bool:

        def check_exact(value: object) -> object:
            if type(value) is tp:
                return value
            return _coerce(kind, name, tp, value)

        return check_exact
    return lambda value: _coerce(kind, name, tp, value)


def _checkers(cls: type[Message]) -> tuple[tuple[str, Callable[[object], object]], ...]:
    cached = _CHECKERS.get(cls)
    if cached is None:
        cached = tuple((name, _checker(cls.kind, name, tp)) for name, tp in _field_types(cls))
        _CHECKERS[cls] = cached
    return cached


@dataclass(frozen=True)
class Message:
    """Base of every bus message. Subclasses declare ``kind`` as a class keyword."""

    kind: ClassVar[str] = ""
    stamp: float  # [s] when the data was sampled, cell monotonic clock

    def __init_subclass__(cls, *, kind: str = "", **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if not kind:
            raise TypeError(
                f"message class {cls.__name__} needs a kind: class X(Message, kind=...)"
            )
        if kind in _REGISTRY:
            raise TypeError(f"message kind {kind!r} is already {_REGISTRY[kind].__name__}")
        cls.kind = kind
        _REGISTRY[kind] = cls

    def __post_init__(self) -> None:
        fields = self.__dict__
        for name, check in _checkers(type(self)):
            fields[name] = check(fields[name])
        if self.stamp < 0.0:
            raise MessageError(self.kind, "stamp", "is negative; stamps are ≥ 0", value=self.stamp)
        self._check()

    def _check(self) -> None:
        """Checks beyond each field's type (lengths that must agree, norms); raise MessageError."""

    def to_dict(self) -> dict[str, object]:
        """The fields by name (tuples stay tuples)."""
        return {name: getattr(self, name) for name, _ in _field_types(type(self))}

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(name for name, _ in _field_types(cls))


def message_types() -> Mapping[str, type[Message]]:
    """Every registered message class by kind."""
    return dict(_REGISTRY)


def message_type(kind: str) -> type[Message]:
    """The message class of `kind`, or MessageError listing the known kinds."""
    try:
        return _REGISTRY[kind]
    except KeyError:
        known = ", ".join(sorted(_REGISTRY))
        raise MessageError(kind, "<kind>", f"unknown message kind; known: {known}") from None


@dataclass(frozen=True)
class JointState(Message, kind="joint_state"):
    """A joint-space snapshot of an n-joint mechanism. ``tau``, ``q_ref`` and ``v_ref`` are either
    n long or empty (not available)."""

    q: tuple[float, ...]  # [rad] or [m] per joint, shape (n,)
    tau: tuple[float, ...] = ()  # [N·m] or [N] measured/commanded effort, (n,) or ()
    q_ref: tuple[float, ...] = ()  # [rad] or [m] position reference, (n,) or ()
    v_ref: tuple[float, ...] = ()  # [rad/s] or [m/s] velocity reference, (n,) or ()

    def _check(self) -> None:
        n = len(self.q)
        if n == 0:
            raise MessageError(self.kind, "q", "is empty; a joint state has at least one joint")
        for name in ("tau", "q_ref", "v_ref"):
            value: tuple[float, ...] = getattr(self, name)
            if value and len(value) != n:
                raise MessageError(
                    self.kind,
                    name,
                    f"has {len(value)} entries, q has {n}; give {n} or none",
                    value=value,
                )


@dataclass(frozen=True)
class PoseSample(Message, kind="pose"):
    """The pose X_parent_child: frame `child`'s position and orientation in frame `parent`
    (e.g. parent "S" tracker source, child "R" receiver). Quaternion in x, y, z, w order."""

    position: tuple[float, float, float]  # [m] p_parent of child's origin
    quaternion: tuple[float, float, float, float]  # unit, x y z w
    parent: str  # frame the pose is expressed in
    child: str  # frame whose pose this is

    def _check(self) -> None:
        x, y, z, w = self.quaternion
        norm = math.sqrt(x * x + y * y + z * z + w * w)
        if abs(norm - 1.0) > QUATERNION_NORM_TOL:
            raise MessageError(
                self.kind,
                "quaternion",
                f"has norm {norm:.9g}, not 1 within {QUATERNION_NORM_TOL:g}",
                value=self.quaternion,
            )
        for name, frame in (("parent", self.parent), ("child", self.child)):
            if not frame or frame != frame.strip() or "/" in frame:
                raise MessageError(
                    self.kind,
                    name,
                    "is not a frame name (non-empty, no spaces or '/')",
                    value=frame,
                )


@dataclass(frozen=True)
class Status(Message, kind="status"):
    """A device's heartbeat: alive and looping at `rate_hz`."""

    alive: bool
    rate_hz: float  # [Hz] measured loop rate, ≥ 0

    def _check(self) -> None:
        if self.rate_hz < 0.0:
            raise MessageError(self.kind, "rate_hz", "is negative", value=self.rate_hz)


@dataclass(frozen=True)
class EStop(Message, kind="estop"):
    """An emergency stop request; `reason` says who and why."""

    reason: str

    def _check(self) -> None:
        if not self.reason.strip():
            raise MessageError(self.kind, "reason", "is empty; say who stopped and why")


@dataclass(frozen=True)
class TaskPoint(Message, kind="task_point"):
    """Where the task wants the pen tip at `stamp`: the reference point in the workpiece frame
    the robot is steering to, and whether the pen is down (drawing) there."""

    p_P: tuple[float, float, float]  # [m] reference tip position in the palette frame P
    pen_down: bool


ROBOT_MODES = ("starting", "running", "stopping", "holding", "done")


@dataclass(frozen=True)
class RobotMode(Message, kind="robot_mode"):
    """The robot's state machine: running a task, stopping (a controlled stop under way),
    holding (at rest, servoing on the stop position), or done. `reason` says why it left
    running (empty while running)."""

    mode: str
    reason: str = ""

    def _check(self) -> None:
        if self.mode not in ROBOT_MODES:
            raise MessageError(
                self.kind, "mode", f"is not one of {', '.join(ROBOT_MODES)}", value=self.mode
            )


COMMANDS = ("start", "pause", "resume", "stop", "speed")
SPEED_RANGE = (0.05, 1.0)  # the task clock's rate a `speed` command may set


@dataclass(frozen=True)
class Command(Message, kind="command"):
    """An operator's request to the robot: start the task, pause (a controlled stop, holding),
    resume (re-approach the task where it paused), stop (end the run, at rest), or speed (run
    the task's clock at `value` × its timing, within SPEED_RANGE: slower is always feasible)."""

    action: str
    source: str = ""  # who asked (the daemon, a viewer, a test)
    value: float = 1.0  # speed: the task clock's rate [-]; unused by the other actions

    def _check(self) -> None:
        if self.action not in COMMANDS:
            raise MessageError(
                self.kind, "action", f"is not one of {', '.join(COMMANDS)}", value=self.action
            )
        low, high = SPEED_RANGE
        if self.action == "speed" and not low <= self.value <= high:
            raise MessageError(
                self.kind, "value", f"speed must be within {low:g}..{high:g}", value=self.value
            )


@dataclass(frozen=True)
class RigState(Message, kind="rig_state"):
    """A rig's state for viewers and recordings: `values[i]` is the quantity named by the i-th
    comma-separated entry of `names` (SI units, the rig's docs list them), e.g.
    names="t,pan,tilt,ball_x,ball_y,ball_z"."""

    names: str
    values: tuple[float, ...]

    def _check(self) -> None:
        count = len(self.names.split(",")) if self.names else 0
        if count != len(self.values):
            raise MessageError(
                self.kind, "values", f"has {len(self.values)} numbers for {count} names"
            )


@dataclass(frozen=True)
class RigEvent(Message, kind="rig_event"):
    """One outcome of a rig's run: a trial (a throw, a swing-up, a stabiliser run) or, last,
    event="summary", whose `detail` is the rig's section of the run report. `detail` is a JSON
    object."""

    event: str
    detail: str = "{}"

    def _check(self) -> None:
        if not self.event.strip():
            raise MessageError(self.kind, "event", "is empty")
        try:
            parsed = json.loads(self.detail)
        except ValueError as error:
            raise MessageError(self.kind, "detail", f"is not JSON: {error}") from None
        if not isinstance(parsed, dict):
            raise MessageError(self.kind, "detail", "is not a JSON object")


TASK_SOURCE_LIMIT = 200_000  # [characters] of a task file or an SVG sent over the bus


@dataclass(frozen=True)
class TaskSource(Message, kind="task_source"):
    """A task to draw next, as its files' text, so it travels between hosts: the task TOML
    and the SVG its `svg` strokes name (`file = svg_file`, a plain file name). `source` says
    who asked."""

    name: str
    toml: str
    svg: str = ""
    svg_file: str = "task.svg"
    source: str = ""

    def _check(self) -> None:
        if not self.name.strip():
            raise MessageError(self.kind, "name", "is empty")
        plain = self.svg_file and "/" not in self.svg_file and "\\" not in self.svg_file
        if not plain or self.svg_file.startswith("."):
            raise MessageError(
                self.kind, "svg_file", "must be a plain file name", value=self.svg_file
            )
        for name in ("toml", "svg"):
            if len(getattr(self, name)) > TASK_SOURCE_LIMIT:
                raise MessageError(
                    self.kind, name, f"is longer than {TASK_SOURCE_LIMIT} characters"
                )


@dataclass(frozen=True)
class Notice(Message, kind="notice"):
    """Something the operator should read: a task refused, a choice applied. `task` names the
    task it concerns ("" none)."""

    text: str
    refused: bool = False
    task: str = ""


@dataclass(frozen=True)
class MotionChoice(Message, kind="motion_choice"):
    """The palette's next program: `motion` a JSON object, the cell file's [plotter].motion
    table (kind, speed, extent, heading_deg, turn_rate, turn_amplitude_deg, seed)."""

    name: str
    motion: str
    source: str = ""

    def _check(self) -> None:
        try:
            parsed = json.loads(self.motion)
        except ValueError as error:
            raise MessageError(self.kind, "motion", f"is not JSON: {error}") from None
        if not isinstance(parsed, dict):
            raise MessageError(self.kind, "motion", "is not a JSON object")
