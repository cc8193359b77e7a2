"""A small TOML writer for robot tables: tests write changed copies of the shipped robot file."""

from __future__ import annotations

import json
import math
from typing import Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, list):
        return "[" + ", ".join(_value(e) for e in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(e)}" for k, e in v.items()) + " }"
    raise TypeError(v)


def dump_robot(data: dict[str, Any]) -> str:
    """TOML of a robot table: scalars, [tables], [[arrays of tables]] with [their.sub-tables]."""
    lines: list[str] = []
    for key, v in data.items():
        if not isinstance(v, dict) and not (isinstance(v, list) and v and isinstance(v[0], dict)):
            lines.append(f"{key} = {_value(v)}")
    for key, v in data.items():
        if isinstance(v, dict):
            lines.append(f"\n[{key}]")
            lines += [f"{k} = {_value(e)}" for k, e in v.items()]
    for key, v in data.items():
        if isinstance(v, list) and v and isinstance(v[0], dict):
            for row in v:
                lines.append(f"\n[[{key}]]")
                lines += [f"{k} = {_value(e)}" for k, e in row.items() if not isinstance(e, dict)]
                for k, e in row.items():
                    if isinstance(e, dict):
                        lines.append(f"\n[{key}.{k}]")
                        lines += [f"{kk} = {_value(ee)}" for kk, ee in e.items()]
    return "\n".join(lines) + "\n"
