"""The cell's stream catalogue: which message kind each stream name carries, and the pose
message helpers every device uses.

A stream's name (the last part of its key) fixes its message kind for the whole cell, so a
recorder, a viewer or a replay can decode any stream without being told who publishes it.
"""

from __future__ import annotations

from cellctl.bus.messages import (
    Command,
    EStop,
    JointState,
    Message,
    MotionChoice,
    Notice,
    PoseSample,
    RigEvent,
    RigState,
    RobotMode,
    Status,
    TaskPoint,
    TaskSource,
)
from cellctl.geometry import Array, quaternion_from_rotation, transform_from_quaternion

POSE = "pose"  # tracker: X_SR measured (S → R)
PALETTE = "palette"  # plotter: the palette's true pose X_WP (W → P), simulation only
PALETTE_ESTIMATE = "palette_estimate"  # robot: X_BP̂ as its estimator has it (B → P)
JOINTS = "joints"  # robot: measured q, commanded tau, the setpoint q_ref / v_ref
TASK = "task"  # robot: the task's reference tip point in P and the pen state
MODE = "mode"  # robot: running / stopping / holding / done, with the reason
STATUS = "status"  # every device: alive and its loop rate, 1 Hz
ESTOP = "estop"  # anyone: stop the robot now
COMMAND = "command"  # operator: start, pause, resume, stop
SETPOINT = "setpoint"  # anyone: a joint target for a single-axis device (JointState q)
RIG_STATE = "rig_state"  # a rig (juggler, pendulum): its state, decimated for viewers
OUTCOME = "outcome"  # a rig: one event per trial, then the "summary" (its report section)
TASK_CHOICE = "task_choice"  # operator (viewer): the task to draw next, for the daemon to check
TASK_LOAD = "task_load"  # daemon: a checked task for the robot to draw next
MOTION_CHOICE = "motion_choice"  # operator (viewer): the palette's next program, for the daemon
MOTION_LOAD = "motion_load"  # daemon: a checked program for the plotter to run next
NOTICE = "notice"  # daemon: what the operator should read (a task refused, a choice applied)

STREAM_KINDS: dict[str, type[Message]] = {
    POSE: PoseSample,
    PALETTE: PoseSample,
    PALETTE_ESTIMATE: PoseSample,
    JOINTS: JointState,
    TASK: TaskPoint,
    MODE: RobotMode,
    STATUS: Status,
    ESTOP: EStop,
    COMMAND: Command,
    SETPOINT: JointState,
    RIG_STATE: RigState,
    OUTCOME: RigEvent,
    TASK_CHOICE: TaskSource,
    TASK_LOAD: TaskSource,
    MOTION_CHOICE: MotionChoice,
    MOTION_LOAD: MotionChoice,
    NOTICE: Notice,
}


def pose_message(stamp: float, X: Array, parent: str, child: str) -> PoseSample:
    """The PoseSample of X_parent_child."""
    p = X[:3, 3]
    return PoseSample(
        stamp=stamp,
        position=(float(p[0]), float(p[1]), float(p[2])),
        quaternion=quaternion_from_rotation(X[:3, :3]),
        parent=parent,
        child=child,
    )


def pose_matrix(message: PoseSample) -> Array:
    """The (4, 4) transform a PoseSample carries."""
    return transform_from_quaternion(message.quaternion, message.position)
