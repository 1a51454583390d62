"""Reading a scene's TOML file with the project's errors, without the engine.

Only the standard library: the command line reads a scene with
:func:`preflight_scene` before it imports numpy, colour-science or numba,
so a missing file or a syntax error is answered at once; ``load_scene``
reads it with :func:`read_toml` and the scene's size limit.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from pathlib import Path

from colorstation.errors import SceneError

EXPECTED = "a scene TOML file"
PREFLIGHT_BYTES = 1 << 20
"""Larger files are left to ``load_scene``, which checks them against the scene's size limit first."""


def read_toml(path: str | Path, size_problem: Callable[[Path], str | None] | None = None) -> tuple[Path, dict]:
    """The resolved path and the parsed tables of a scene TOML file.

    ``size_problem(path)`` says why the file is too big to read (None when
    it is not); it is asked before the file is read.

    Raises
    ------
    SceneError
        The file is missing, a directory, a loop of symbolic links,
        unreadable, too big, not UTF-8 or not valid TOML (the parser's
        message names the line and column).
    """
    path = Path(path)
    try:
        path = path.resolve(strict=True)
        if path.is_dir():
            raise SceneError("is a directory", file=path, expected=f"{EXPECTED}, e.g. {path / 'scene.toml'}")
        too_big = size_problem(path) if size_problem is not None else None
        if too_big:
            raise SceneError(too_big, file=path, expected=EXPECTED)
        return path, tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SceneError("file not found", file=path, expected=EXPECTED) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"not valid TOML: {exc}", file=path) from None
    except (OSError, RuntimeError) as exc:  # a symlink loop, no permission
        why = "a loop of symbolic links" if isinstance(exc, RuntimeError) or exc.errno == 40 else exc.strerror
        raise SceneError(f"cannot be read: {why}", file=path, expected=EXPECTED) from None


def preflight_scene(path: str | Path) -> None:
    """Raise the SceneError ``load_scene`` would for a missing, unreadable or malformed TOML file.

    A file above PREFLIGHT_BYTES is not read here: ``load_scene`` checks it
    against the scene's own size limit before reading it.
    """
    try:
        if Path(path).stat().st_size > PREFLIGHT_BYTES:
            return
    except OSError:
        pass  # read_toml names the problem
    read_toml(path)
