"""Where colorstation keeps what it computes once: the user cache directory.

Only the standard library, so that ``--help`` can name the place without
importing the engine. ``$COLORSTATION_CACHE`` moves the cache (``off``
switches it off); otherwise it is ``$XDG_CACHE_HOME/colorstation``, by
default ``~/.cache/colorstation`` (the XDG rule platformdirs follows on
Linux; ``%LOCALAPPDATA%\\colorstation\\Cache`` on Windows, ``~/Library/Caches/colorstation``
on macOS).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ENV = "COLORSTATION_CACHE"
OFF = ("off", "0", "no", "none")


def cache_dir() -> Path | None:
    """The cache directory (not created here), or None when ``$COLORSTATION_CACHE=off``."""
    value = os.environ.get(ENV, "").strip()
    if value.lower() in OFF:
        return None
    if value:
        return Path(value).expanduser()
    if sys.platform == "win32" and os.environ.get("LOCALAPPDATA"):
        return Path(os.environ["LOCALAPPDATA"]) / "colorstation" / "Cache"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / "colorstation"
    base = os.environ.get("XDG_CACHE_HOME", "").strip()
    return (Path(base) if base else Path.home() / ".cache") / "colorstation"


def cache_dir_text() -> str:
    """The cache directory for messages (``off`` when switched off)."""
    path = cache_dir()
    return f"off (${ENV})" if path is None else str(path)
