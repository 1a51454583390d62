"""The known keys of every table of a scene file, and the check that warns about the rest.

A misspelt key (``floor_raito``) or table (``[projector.left]``) would otherwise do
nothing and nobody would know; :func:`unknown_keys` names each one with the nearest
valid name (difflib). **Every key a scene may hold is listed in** :data:`SCENE_KEYS`:
whoever adds a key to the scene format adds it here (and to docs/formats.md).

Table paths are dotted; ``*`` stands for a name the user chooses (a projector, a
material, a variant). A table whose path has no entry here holds user names (the
``[materials]``, ``[projectors]``, ``[variants]`` and ``[fiducials]`` tables, a
variant's materials) and its names are not checked; the tables below it are.
"""

from __future__ import annotations

import difflib
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path

from colorstation.errors import SceneWarning

SCENE_KEYS: dict[str, frozenset[str]] = {
    key: frozenset(names)
    for key, names in {
        "": (
            "schema_version",
            "name",
            "units",
            "observer",
            "mesh",
            "materials",
            "ambient",
            "design",
            "projectors",
            "variants",
            "fiducials",  # issue 11a: cross-hair registration targets, NAME = [x, y, z]
            "interreflection",  # issue 18: light bounced between the object's faces
        ),
        "mesh": ("path",),
        "materials.*": ("reflectance", "faces"),
        "ambient": ("irradiance", "up", "floor_ratio"),
        "design": (
            "illuminant",  # an illuminant name, a CSV SPD, or "room" (issue 12: the ambient light)
            "illuminance",
            "reference_white",
            "adaptation",  # issue 12: chromatic adaptation to the design white (CAT16)
        ),
        "projectors.*": (
            "resolution",
            "intrinsics",
            "distortion",
            "measurement",
            "measurement_pose",
            "measurement_surface",
            "pose",
            "tracking",
            "uniformity",  # issue 11b: per-pixel falloff correction
            "lut_model",  # issue 16: invert a model fitted to a sparse LUT
        ),
        "projectors.*.intrinsics": ("fx", "fy", "cx", "cy"),
        "projectors.*.measurement_surface": ("distance", "cos_incidence", "reflectance"),
        "projectors.*.tracking": ("body", "target_to_projector"),
        "projectors.*.uniformity": ("measurement", "reflectance"),
        "variants.*.*": ("lab", "xyz", "reflectance"),
        "interreflection": ("bounces",),
    }.items()
}


def _pattern(path: tuple[str, ...], schema: Mapping[str, frozenset[str]]) -> frozenset[str] | None:
    """The known keys of the table at ``path`` (its segments), or None for a table of user names."""
    for pattern, names in schema.items():
        parts = tuple(pattern.split(".")) if pattern else ()
        if len(parts) == len(path) and all(p in ("*", s) for p, s in zip(parts, path)):
            return names
    return None


def unknown_keys(data: Mapping, schema: Mapping[str, frozenset[str]] = SCENE_KEYS) -> Iterator[tuple[str, str]]:
    """Walk the parsed TOML ``data`` and yield ``(dotted key, message)`` for each key that
    ``schema`` does not know, the message naming the nearest valid name (or listing them)."""
    stack: list[tuple[tuple[str, ...], Mapping]] = [((), data)]
    while stack:
        path, table = stack.pop()
        known = _pattern(path, schema)
        for key, value in table.items():
            dotted = ".".join((*path, key))
            if known is not None and key not in known:
                kind = "table" if isinstance(value, Mapping) else "key"
                where = f"[{'.'.join(path)}]" if path else "the scene's top level"
                near = difflib.get_close_matches(key, sorted(known), n=1, cutoff=0.6)
                hint = f"did you mean {near[0]!r}?" if near else "valid: " + ", ".join(sorted(known))
                yield dotted, f"unknown {kind} {key!r} in {where} is ignored; {hint}"
            elif isinstance(value, Mapping):
                stack.append(((*path, key), value))


def warn_unknown_keys(data: Mapping, file: str | Path, schema: Mapping[str, frozenset[str]] = SCENE_KEYS) -> list[str]:
    """Warn (:class:`~colorstation.errors.SceneWarning`) about each unknown key of ``data``, read
    from ``file``; returns the warnings' texts (``FILE: KEY: message``), sorted by key."""
    texts = [f"{file}: {key}: {message}" for key, message in sorted(unknown_keys(data, schema))]
    for text in texts:
        warnings.warn(text, SceneWarning, stacklevel=3)
    return texts
