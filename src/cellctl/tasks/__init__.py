"""Drawing tasks written in the workpiece frame P: task files, their timing, pre-motion checks.

    task = load_task("cells/tasks/ellipse.toml")      # parsed and validated (ConfigError)
    path = task.timed()                                # TimedPath in P, C1, within the limits
    check_task(arm, path, palette_poses(X_BW, motion, 20.0, 200))   # UnreachableError
    point = path.at(t)                                 # TaskPoint(p_P, v_P, pen_down), ≈µs

Task file schema (TOML). Lengths are in `units`; speeds in units/s, accelerations in units/s²,
jerk in units/s³; angles in degrees. z is the height above the palette plane in P.

    name = "ellipse"            # optional; default: the file's stem
    description = "…"           # optional
    units = "mm"                # "mm" (default) or "m"

    [pen]
    down = 0.0                  # z of the tip while drawing (default 0)
    up = 10.0                   # z while travelling between strokes (default 10 mm), > down

    [speed]                     # all positive
    draw = 50.0                 # along the strokes (default 50 mm/s)
    travel = 100.0              # pen-up moves between strokes (default 100 mm/s)
    approach = 20.0             # the vertical move down onto each stroke (default 20 mm/s)
    retract = 40.0              # the vertical move up off each stroke (default 40 mm/s)

    [limits]                    # Cartesian, on the tip in P
    acceleration = 1000.0       # bound on |a| (default 1 m/s²)
    jerk = 20000.0              # bound on the jerk along the path (default 20 m/s³)

    [path]
    tolerance = 0.05            # chord tolerance of curve sampling and corner blends (0.05 mm)
    corner = 15.0               # turns sharper than this [deg] stop the pen (default 15°);
                                # gentler ones are rounded within `tolerance` at speed

    [[stroke]]                  # one or more; each a pen-down stroke, in order
    type = "line"               # line | polyline | arc | circle | ellipse | svg
    name = "edge"               # optional; default "<type>#<index>"
    continue = false            # true: no pen lift; must start where the previous one ends
    # line:     from = [x, y], to = [x, y]
    # polyline: points = [[x, y], …] (two or more), closed = false
    # arc:      center = [0, 0], radius, start_angle, end_angle, direction = "ccw" | "cw"
    # circle:   center = [0, 0], radius, start_angle = 0, laps = 1, direction = "ccw"
    # ellipse:  center = [0, 0], semi_axes = [a, b], rotation = 0 (of the a axis from x),
    #           start_angle = 0 (parametric, from the a axis), laps = 1, direction = "ccw"
    # svg:      file (relative to the task file), scale = 1 (units per SVG user unit),
    #           offset = [0, 0], flip_y = true (SVG's y points down), center = false (centre
    #           the drawing's bounding box on offset); every subpath becomes a stroke

Every stroke is approached vertically from pen-up height, drawn, and left vertically; between
strokes the pen travels in a straight line at pen-up height. The timed path starts at rest above
the first stroke's start and ends at rest above the last stroke's end. Unknown keys, wrong
types, non-positive speeds or limits and the like raise `ConfigError` naming the file, the
table (`[speed]`, `stroke[2] (arc)`) and the key.
"""

from cellctl.tasks._check import (
    JointSpeedError,
    TipSpeedError,
    check_joint_speeds,
    check_task,
    check_tip_speed,
    palette_poses,
    pen_down_targets,
)
from cellctl.tasks._curves import Cubic, Curve, EllipticArc, Line
from cellctl.tasks._load import STROKE_TYPES, UNITS, load_task, parse_task
from cellctl.tasks._svg import parse_path, read_svg
from cellctl.tasks._task import Stroke, Task
from cellctl.tasks._text import TaskText, svg_task, task_from_text, task_text
from cellctl.tasks._timing import Segment, TaskPoint, TimedPath, time_task

__all__ = [
    "STROKE_TYPES",
    "UNITS",
    "Cubic",
    "Curve",
    "EllipticArc",
    "JointSpeedError",
    "Line",
    "Segment",
    "Stroke",
    "Task",
    "TaskPoint",
    "TaskText",
    "TimedPath",
    "TipSpeedError",
    "check_joint_speeds",
    "check_task",
    "check_tip_speed",
    "load_task",
    "palette_poses",
    "parse_path",
    "parse_task",
    "pen_down_targets",
    "read_svg",
    "svg_task",
    "task_from_text",
    "task_text",
    "time_task",
]
