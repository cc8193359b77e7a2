"""Reading a TOML file (a cell, a task, a robot): every way it can fail is a ConfigError that
names the file, and for text that is not UTF-8 the line."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from cellctl.errors import ConfigError


def read_toml(path: Path, what: str) -> tuple[str, dict[str, Any]]:
    """The text of the `what` (say, "cell file") at `path` and its tables. A byte-order mark,
    which some editors write and TOML does not allow, is dropped."""
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the {what}: {error.strerror or error}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line = raw[: error.start].count(b"\n") + 1
        raise ConfigError(f"{path}:{line}: the {what} is not UTF-8 text ({error.reason})") from None
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML: {error}") from None
