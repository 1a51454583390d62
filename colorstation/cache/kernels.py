"""Telling the user that numba is compiling, the one long wait of a first run.

Kernels are compiled on their first call and kept by numba (``cache=True``)
in ``__pycache__`` beside the modules (numba's own rule; ``$NUMBA_CACHE_DIR``
moves them); later runs load them in well under a second. A first run in a
fresh clone compiles the kernels its command uses, which takes tens of
seconds, so commands that solve call :func:`announce_compilation` and the
user sees one line on stderr instead of a silent terminal; a kernel that a
second process compiles meanwhile (cache.precompile) is announced with it.
"""

from __future__ import annotations

import atexit
import os
import sys
import threading
import time

MESSAGE = (
    "colorstation: compiling kernels, once: this takes up to a minute on a small machine; "
    "numba keeps them in {where}, so later runs start in seconds …"
)

_lock = threading.Lock()
_state = {"installed": False, "announced": False, "started": None, "depth": 0, "seconds": 0.0, "count": 0}


def numba_cache_text() -> str:
    """Where numba keeps the compiled kernels, for messages: ``$NUMBA_CACHE_DIR`` or beside the code."""
    where = os.environ.get("NUMBA_CACHE_DIR", "").strip()
    return where if where else "__pycache__ beside the code"


def say(text: str, stream=None) -> None:
    """Print a line to ``stream`` (stderr as it is now), ignoring a closed stream."""
    # a test runner or a caller may have swapped or closed the stderr of the first call
    try:
        print(text, file=stream if stream is not None else sys.stderr, flush=True)
    except (ValueError, OSError):
        pass


def _announce_once(stream=None) -> None:
    with _lock:
        if _state["announced"]:
            return
        _state["announced"] = True
    say(MESSAGE.format(where=numba_cache_text()), stream)


def announce_helper(text: str, stream=None) -> None:
    """Print ``text`` (what a second process compiles) after :data:`MESSAGE`, which comes first once."""
    _announce_once(stream)
    say(text, stream)


def announce_compilation(stream=None) -> None:
    """Print :data:`MESSAGE` to ``stream`` (stderr) at the first kernel compilation of this process.

    A cached kernel loads without a compilation event, so a warm run prints
    nothing; a run that compiled prints a summary line when it exits.
    """
    from numba.core import event

    with _lock:
        if _state["installed"]:
            return
        _state["installed"] = True

    class _Notice(event.Listener):
        def on_start(self, ev) -> None:
            with _lock:
                _state["depth"] += 1
                if _state["depth"] > 1:
                    return
                _state["started"] = time.perf_counter()
                _state["count"] += 1
            _announce_once(stream)

        def on_end(self, ev) -> None:
            with _lock:
                _state["depth"] -= 1
                if _state["depth"] == 0 and _state["started"] is not None:
                    _state["seconds"] += time.perf_counter() - _state["started"]

    event.register("numba:compile", _Notice())

    def summary() -> None:
        from colorstation.cache.precompile import helper_seconds

        elsewhere, elsewhere_cpu = helper_seconds()
        if not _state["count"] and not elsewhere:
            return
        both = f" here, {elsewhere:.0f} s ({elsewhere_cpu:.0f} s of CPU) in a second process meanwhile,"
        both = both if elsewhere else ""
        say(
            f"colorstation: kernels compiled in {_state['seconds']:.0f} s{both} and cached; the next run loads them",
            stream,
        )

    atexit.register(summary)


def compiled_seconds() -> tuple[int, float]:
    """(kernels compiled at top level, seconds spent compiling) in this process so far."""
    with _lock:
        return _state["count"], _state["seconds"]
