"""The region file of ``colorstation plan poses`` (docs/formats.md, "Pose guidance").

``position_min``/``position_max`` bound the projector positions (scene units),
``aim`` is the point every candidate looks at (no roll); the optional keys are
the room's constraints: ``min_distance`` to the object, ``min_lit`` (the share of
the object's area a pose must light at all) and ``[[avoid]]`` boxes
(``min``/``max``) where no projector may stand.
"""

from __future__ import annotations

import difflib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from colorstation.errors import ColorstationError, SceneWarning
from colorstation.io.toml_file import read_toml

REGION_KEYS = ("position_min", "position_max", "aim", "min_distance", "min_lit", "avoid")
AVOID_KEYS = ("min", "max")
REGION_BYTES = 1 << 20


@dataclass(frozen=True)
class Region:
    """Where projectors may stand.

    Attributes
    ----------
    position_min, position_max : (3,) float64 corners of the allowed box (scene units)
    aim : (3,) float64 the point every candidate looks at
    min_distance : smallest distance from the lens to the object's surface (scene units)
    min_lit : smallest share (0…1) of the object's area a pose must light
    avoid : tuple of ((3,), (3,)) min/max corners of boxes no projector may stand in
    source : the file it came from
    """

    position_min: np.ndarray
    position_max: np.ndarray
    aim: np.ndarray
    min_distance: float = 0.0
    min_lit: float = 0.0
    avoid: tuple = ()
    source: str = ""
    warnings: tuple = field(default=())

    @property
    def size(self) -> np.ndarray:
        """(3,) edge lengths of the box."""
        return self.position_max - self.position_min

    def in_avoided_box(self, positions: np.ndarray) -> np.ndarray:
        """(n,) bool: which of ``positions`` (n, 3) lie in an ``[[avoid]]`` box."""
        positions = np.atleast_2d(positions)
        out = np.zeros(len(positions), dtype=bool)
        for lo, hi in self.avoid:
            out |= np.all((positions >= lo) & (positions <= hi), axis=1)
        return out


def _nearest_hint(key: str, known: tuple[str, ...]) -> str:
    near = difflib.get_close_matches(key, sorted(known), n=1, cutoff=0.6)
    return f"did you mean {near[0]!r}?" if near else "valid: " + ", ".join(sorted(known))


def _unknown(data: dict, known: tuple[str, ...], where: str, path: Path) -> list[str]:
    texts = [
        f"{path}: {key}: unknown key {key!r} in {where} is ignored; {_nearest_hint(key, known)}"
        for key in sorted(data)
        if key not in known
    ]
    for text in texts:
        warnings.warn(text, SceneWarning, stacklevel=3)
    return texts


def _vector(data: dict, key: str, path: Path, default=None) -> np.ndarray:
    if key not in data:
        if default is not None:
            return np.asarray(default, dtype=np.float64)
        raise ColorstationError(f"missing '{key}'", file=path, key=key, expected="[x, y, z] in scene units")
    try:
        value = np.asarray(data[key], dtype=np.float64)
    except (TypeError, ValueError):
        value = np.empty(0)
    if value.shape != (3,) or not np.all(np.isfinite(value)):
        raise ColorstationError(f"{key} = {data[key]!r}", file=path, key=key, expected="3 finite numbers [x, y, z]")
    return value


def _number(data: dict, key: str, path: Path, lo: float, hi: float) -> float:
    value = data.get(key, 0.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise ColorstationError(f"{key} = {value!r}", file=path, key=key, expected=f"a number in [{lo:g}, {hi:g}]")
    return float(value)


def _box(lo: np.ndarray, hi: np.ndarray, path: Path, key: str) -> None:
    if np.any(hi < lo):
        raise ColorstationError(
            f"{key}: max {hi.tolist()} is below min {lo.tolist()}", file=path, key=key, expected="max ≥ min on x, y, z"
        )


def load_region(path: str | Path) -> Region:
    """Read and check a region TOML file.

    Raises
    ------
    ColorstationError
        A missing or malformed file, a missing corner or aim, a box whose max
        lies below its min, a share outside 0…1, a negative distance.
    """
    path, data = read_toml(path, lambda p: "larger than 1 MiB" if p.stat().st_size > REGION_BYTES else None)
    texts = _unknown(data, REGION_KEYS, "the region file", path)
    lo, hi = _vector(data, "position_min", path), _vector(data, "position_max", path)
    _box(lo, hi, path, "position_max")
    aim = _vector(data, "aim", path)
    avoid_rows = data.get("avoid", [])
    if not isinstance(avoid_rows, list) or not all(isinstance(row, dict) for row in avoid_rows):
        raise ColorstationError(
            "avoid must be boxes", file=path, key="avoid", expected="[[avoid]] tables with min, max"
        )
    avoid = []
    for i, row in enumerate(avoid_rows):
        texts += _unknown(row, AVOID_KEYS, f"[[avoid]] #{i + 1}", path)
        a_lo, a_hi = _vector(row, "min", path), _vector(row, "max", path)
        _box(a_lo, a_hi, path, f"avoid[{i}].max")
        avoid.append((a_lo, a_hi))
    return Region(
        lo,
        hi,
        aim,
        min_distance=_number(data, "min_distance", path, 0.0, np.inf),
        min_lit=_number(data, "min_lit", path, 0.0, 1.0),
        avoid=tuple(avoid),
        source=str(path),
        warnings=tuple(texts),
    )
