"""Typed access to a scene's TOML tables, with errors that name the file and the key."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from colorstation.errors import ColorstationError, SceneError
from colorstation.io.spectrum_files import read_spectrum
from colorstation.poses import Pose, load_pose
from colorstation.schema import limits
from colorstation.spectra import check_reflectance


class TableReader:
    """Typed access to the TOML tree with errors that name file and key."""

    def __init__(self, path: Path):
        self.path = path
        self.base = path.parent

    def error(self, key: str, message: str, expected: str | None = None) -> SceneError:
        return SceneError(message, file=self.path, key=key, expected=expected)

    def table(self, data: Any, key: str, required: bool = True) -> dict:
        if data is None and not required:
            return {}
        if not isinstance(data, dict):
            raise self.error(key, "missing" if data is None else "not a table", "a [table]")
        return data

    def get(self, data: dict, key: str, name: str, types, expected: str, default=...):
        if name not in data:
            if default is ...:
                raise self.error(f"{key}.{name}" if key else name, "missing", expected)
            return default
        value = data[name]
        if isinstance(value, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
            raise self.error(f"{key}.{name}" if key else name, f"wrong type {value!r}", expected)
        if not isinstance(value, types):
            raise self.error(f"{key}.{name}" if key else name, f"wrong type {value!r}", expected)
        return value

    def vector(self, data: dict, key: str, name: str, n: int, default=...) -> np.ndarray:
        value = self.get(data, key, name, list, f"a list of {n} numbers", default)
        if value is default and default is not ...:
            return np.asarray(default, dtype=np.float64)
        if len(value) != n or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise self.error(f"{key}.{name}", f"wrong array length or type {value!r}", f"a list of {n} numbers")
        arr = np.asarray(value, dtype=np.float64)
        if not np.all(np.isfinite(arr)):
            raise self.error(f"{key}.{name}", "not finite", f"{n} finite numbers")
        return arr

    def number(self, data: dict, key: str, name: str, default=..., positive=False) -> float:
        value = float(self.get(data, key, name, (int, float), "a number", default))
        if not np.isfinite(value) or (positive and value <= 0):
            raise self.error(
                f"{key}.{name}", f"invalid value {value!r}", "a positive number" if positive else "a finite number"
            )
        return value

    def file(self, data: dict, key: str, name: str, max_bytes: int = limits.MAX_TEXT_BYTES) -> Path:
        """The existing file ``data[name]`` names (relative to the scene), at most ``max_bytes`` long."""
        value = self.get(data, key, name, str, "a file path (relative to the scene file)")
        try:
            path = (self.base / value).resolve(strict=True)
            problem = None if path.is_file() else "not a file (a directory?)"
            problem = problem or limits.size_problem(path, max_bytes)
        except FileNotFoundError:
            raise self.error(f"{key}.{name}", f"file not found: {self.base / value}", "an existing file") from None
        except (OSError, RuntimeError) as exc:  # RuntimeError: a symlink loop (Python < 3.13)
            loop = isinstance(exc, RuntimeError) or getattr(exc, "errno", None) == 40
            why = "a loop of symbolic links" if loop else (getattr(exc, "strerror", None) or str(exc))
            raise self.error(f"{key}.{name}", f"{self.base / value}: {why}", "an existing file") from None
        if problem:
            raise self.error(f"{key}.{name}", f"{path}: {problem}", "an existing file of a sensible size")
        return path

    def wrap(self, key: str, exc: ColorstationError, path: Path | None = None) -> SceneError:
        """``exc`` as an error of this scene's ``key``. A file outside the scene's folder may be
        anyone's (``../../etc/passwd``): its error says that it is not readable, where (a line
        number) and what was expected, but not the reader's message, which may quote its contents."""
        if path is not None and not path.is_relative_to(self.base):
            line = exc.key if exc.key and re.fullmatch(r"line \d+", exc.key) else None
            where = f" at {line}" if line else ""
            message = f"{path}: cannot be read{where} (contents not shown: the file is outside the scene's folder)"
            return SceneError(message, file=self.path, key=key, expected=exc.expected)
        return SceneError(str(exc), file=self.path, key=key)

    def reflectance(self, data: dict, key: str, name: str = "reflectance") -> np.ndarray:
        path = self.file(data, key, name)
        try:
            return check_reflectance(read_spectrum(path, "reflectance")).resampled()
        except ColorstationError as exc:
            raise self.wrap(f"{key}.{name}", exc, path) from None

    def pose(self, data: dict, key: str, name: str, required=True) -> Pose | None:
        if name not in data and not required:
            return None
        path = self.file(data, key, name)
        try:
            return load_pose(path)
        except ColorstationError as exc:
            raise self.wrap(f"{key}.{name}", exc, path) from None
