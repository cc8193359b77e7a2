"""Loading a hardware driver by name from the repository's `drivers/` folder (design.md: one
folder each, loaded by name from cell files)."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from types import ModuleType

from cellctl.errors import ConfigError

REPOSITORY = Path(__file__).resolve().parents[3]  # holds drivers/ next to src/ (editable install)


def load_driver(name: str) -> ModuleType:
    """The package `drivers.<name>`, importing it from the repository if need be."""
    if not (REPOSITORY / "drivers" / name / "__init__.py").is_file():
        found = sorted(p.parent.name for p in (REPOSITORY / "drivers").glob("*/__init__.py"))
        raise ConfigError(f"no driver {name!r} in {REPOSITORY / 'drivers'}; there are: {found}")
    if str(REPOSITORY) not in sys.path:
        sys.path.insert(0, str(REPOSITORY))
    return importlib.import_module(f"drivers.{name}")
