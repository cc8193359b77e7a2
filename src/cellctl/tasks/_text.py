"""Tasks as text, for a task that travels over the bus (`TaskSource`) instead of from a file:
the TOML (and the SVG its `svg` strokes name) parsed as if read from files, a task file read
back into that text, and the task an uploaded SVG becomes."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cellctl.errors import ConfigError
from cellctl.tasks._load import load_task
from cellctl.tasks._svg import read_svg
from cellctl.tasks._task import Task
from cellctl.tomlfile import read_toml

SVG_FILE = "task.svg"  # the file name the strokes of an uploaded drawing refer to
UPLOAD_SIZE_MM = 60.0  # an uploaded drawing is scaled so its larger side is this long
UPLOAD_SAMPLES = 33  # points per curve to find an upload's extent


class TaskText(NamedTuple):
    """A task's files as text: the TOML, and the one SVG its strokes name (or "")."""

    name: str
    toml: str
    svg: str = ""
    svg_file: str = SVG_FILE


def task_from_text(text: TaskText) -> Task:
    """The task whose file reads `text.toml` beside `text.svg_file` reading `text.svg`;
    ConfigError names the task for anything wrong."""
    with tempfile.TemporaryDirectory(prefix="cellctl-task-") as folder:
        file = Path(folder) / "task.toml"
        file.write_text(text.toml)
        if text.svg:
            (Path(folder) / Path(text.svg_file).name).write_text(text.svg)
        try:
            return load_task(file)
        except ConfigError as error:
            raise ConfigError(str(error).replace(str(file), f"task {text.name!r}")) from None


def task_text(path: Path) -> TaskText:
    """A task file as text, with the SVG its strokes name: one SVG beside the file at most."""
    toml, data = read_toml(path, "task file")
    strokes = data.get("stroke", [])
    files = {str(s.get("file")) for s in strokes if isinstance(s, dict) and s.get("type") == "svg"}
    if not files:
        return TaskText(path.stem, toml)
    if len(files) > 1 or any(Path(f).name != f for f in files):
        raise ConfigError(f"{path}: a task sent to a cell names one SVG file beside it")
    svg_file = files.pop()
    try:
        svg = (path.parent / svg_file).read_text()
    except OSError as error:
        raise ConfigError(f"{path}: cannot read {svg_file}: {error.strerror}") from None
    return TaskText(path.stem, toml, svg, svg_file)


def svg_task(name: str, svg: str, size_mm: float = UPLOAD_SIZE_MM) -> TaskText:
    """The task that draws an SVG centred on the palette origin, its larger side `size_mm`."""
    with tempfile.TemporaryDirectory(prefix="cellctl-svg-") as folder:
        file = Path(folder) / SVG_FILE
        file.write_text(svg)
        try:
            subpaths = read_svg(file)
        except ConfigError as error:
            raise ConfigError(str(error).replace(str(file), f"task {name!r}")) from None
    points = [c.point(np.linspace(0.0, 1.0, UPLOAD_SAMPLES)) for _, cs in subpaths for c in cs]
    if not points:
        raise ConfigError(f"task {name!r}: the SVG has no path to draw")
    extent = float(np.ptp(np.vstack(points), axis=0).max())
    if not extent > 0.0:
        raise ConfigError(f"task {name!r}: the SVG's paths have no extent")
    toml = (
        f'name = "{name}"\nunits = "mm"\n\n[[stroke]]\ntype = "svg"\nfile = "{SVG_FILE}"\n'
        f"scale = {size_mm / extent!r}\ncenter = true\n"
    )
    return TaskText(name, toml, svg, SVG_FILE)
