"""Write a scene file (formats.md "Scene file") from plain data: the demo, the test scenes, tools.

Top-level scalars first, then one ``[table]`` per dict; a dict whose values
are all dicts (``materials``, ``projectors``, ``variants``) becomes one
``[table.NAME]`` per entry; any other dict inside a table is written inline
(``intrinsics = { fx = 1650.0, … }``). ``comments`` puts ``# …`` lines above a
table (``"projectors.rear"``) or a key (``"projectors.main.tracking"``).

>>> print(format_scene_toml({"name": "panel", "mesh": {"path": "panel.obj"}}), end="")
name = "panel"
<BLANKLINE>
[mesh]
path = "panel.obj"
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path


def _value(v) -> str:
    """A TOML value: strings as JSON basic strings (a subset of TOML's), floats by repr."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"{v!r} cannot be written to a scene file")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }" if v else "{}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if hasattr(v, "tolist"):  # numpy scalars and arrays
        return _value(v.tolist())
    raise TypeError(f"{type(v).__name__} has no TOML form")


def _comment(comments: Mapping[str, str], path: str) -> list[str]:
    text = comments.get(path)
    return [f"# {line}" if line else "#" for line in text.splitlines()] if text else []


def _table(lines: list[str], path: str, table: Mapping, comments: Mapping[str, str]) -> None:
    lines += ["", *_comment(comments, path), f"[{path}]"]
    for key, value in table.items():
        lines += _comment(comments, f"{path}.{key}")
        lines.append(f"{key} = {_value(value)}")


def format_scene_toml(scene: Mapping, comments: Mapping[str, str] | None = None) -> str:
    """The TOML text of ``scene`` (nested dicts of str, int, float, bool, lists and dicts)."""
    comments = comments or {}
    lines: list[str] = []
    for key, value in scene.items():
        if not isinstance(value, Mapping):
            lines += _comment(comments, key)
            lines.append(f"{key} = {_value(value)}")
    for key, value in scene.items():
        if not isinstance(value, Mapping):
            continue
        if value and all(isinstance(v, Mapping) for v in value.values()):
            for name, sub in value.items():
                _table(lines, f"{key}.{name}", sub, comments)
        else:
            _table(lines, key, value, comments)
    return "\n".join(lines) + "\n"


def write_scene_toml(path: str | Path, scene: Mapping, comments: Mapping[str, str] | None = None) -> Path:
    """Write :func:`format_scene_toml` of ``scene`` to ``path``; returns the path."""
    path = Path(path)
    path.write_text(format_scene_toml(scene, comments))
    return path
