"""Frozen dataclasses of arrays ↔ flat ``{name: ndarray}`` dicts (for ``.npz`` files).

A field holding an array is stored under its name; a tuple under
``name.0``, ``name.1`` … with its length in ``name.#``; a dict (string
keys) under ``name{0}``, ``name{1}`` … with its keys in ``name{}``; a
nested dataclass under ``name/field``; a number or string as a 0-d array
listed in ``__scalars__``; None in ``__none__``. Arrays come back read-only
where they were (kernels are compiled for the array types they see, so a
cached object must look exactly like a built one).
"""

from __future__ import annotations

import dataclasses
import typing

import numpy as np

SCALARS = "__scalars__"
READONLY = "__readonly__"
NONE = "__none__"


def to_arrays(obj) -> dict[str, np.ndarray]:
    """Flatten dataclass ``obj``; raises TypeError on a field of another kind."""
    out: dict[str, np.ndarray] = {}
    marks: dict[str, list[str]] = {SCALARS: [], READONLY: [], NONE: []}

    def put(name: str, value) -> None:
        if isinstance(value, np.ndarray):
            out[name] = value
            if not value.flags.writeable:
                marks[READONLY].append(name)
        elif value is None:
            marks[NONE].append(name)
        elif isinstance(value, tuple):
            out[f"{name}.#"] = np.asarray(len(value))
            for i, item in enumerate(value):
                put(f"{name}.{i}", item)
        elif isinstance(value, typing.Mapping):
            keys = list(value)
            if not all(isinstance(k, str) for k in keys):
                raise TypeError(f"cannot store field {name!r}: dict keys must be strings")
            out[f"{name}{{}}"] = np.array(keys, dtype=str)
            for i, k in enumerate(keys):
                put(f"{name}{{{i}}}", value[k])
        elif dataclasses.is_dataclass(value):
            for f in dataclasses.fields(value):
                put(f"{name}/{f.name}", getattr(value, f.name))
        elif isinstance(value, (bool, int, float, str, np.number)):
            out[name] = np.asarray(value)
            marks[SCALARS].append(name)
        else:
            raise TypeError(f"cannot store field {name!r} of type {type(value).__name__}")

    for f in dataclasses.fields(obj):
        put(f.name, getattr(obj, f.name))
    for mark, names in marks.items():
        out[mark] = np.array(names, dtype=str)
    return out


def from_arrays(cls, arrays: dict[str, np.ndarray]):
    """Rebuild a ``cls`` flattened by :func:`to_arrays`; KeyError when a field is missing."""
    scalars, readonly, nones = (set(arrays[m].tolist()) for m in (SCALARS, READONLY, NONE))

    def get(name: str, hint):
        if name in nones:
            return None
        if name in arrays:
            a = arrays[name]
            if name in scalars:
                return a.item()
            if name in readonly:
                a.setflags(write=False)
            return a
        if f"{name}.#" in arrays:
            return tuple(get(f"{name}.{i}", None) for i in range(int(arrays[f"{name}.#"])))
        if f"{name}{{}}" in arrays:
            return {k: get(f"{name}{{{i}}}", None) for i, k in enumerate(arrays[f"{name}{{}}"].tolist())}
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            return build(hint, f"{name}/")
        raise KeyError(name)

    def build(kind, prefix: str):
        try:
            hints = typing.get_type_hints(kind)
        except Exception:  # an annotation that does not resolve at run time: no nested dataclasses then
            hints = {}
        return kind(**{f.name: get(prefix + f.name, hints.get(f.name)) for f in dataclasses.fields(kind) if f.init})

    return build(cls, "")
