"""Telling the user that numba is compiling, the one long wait of a first run.

Kernels are compiled on their first call and kept by numba (``cache=True``)
in ``__pycache__`` beside the modules (numba's own rule; ``$NUMBA_CACHE_DIR``
moves them); later runs load them in well under a second. A first run in a
fresh clone compiles the kernels its command uses, which takes tens of
seconds, so commands that solve call :func:`announce_compilation` and the
user sees one line on stderr instead of a silent terminal.
"""

from __future__ import annotations

import atexit
import sys
import threading
import time

MESSAGE = (
    "colorstation: compiling kernels, once: this takes up to a minute on a small machine; "
    "numba keeps them beside the code (__pycache__), so later runs start in seconds …"
)

_lock = threading.Lock()
_state = {"installed": False, "started": None, "depth": 0, "seconds": 0.0, "count": 0}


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

    def say(text: str) -> None:
        # stderr as it is now: a test runner or a caller may have swapped or closed the one of the first call
        try:
            print(text, file=stream if stream is not None else sys.stderr, flush=True)
        except (ValueError, OSError):
            pass

    class _Notice(event.Listener):
        def on_start(self, ev) -> None:
            with _lock:
                _state["depth"] += 1
                if _state["depth"] > 1:
                    return
                _state["started"] = time.perf_counter()
                first = _state["count"] == 0
                _state["count"] += 1
            if first:
                say(MESSAGE)

        def on_end(self, ev) -> None:
            with _lock:
                _state["depth"] -= 1
                if _state["depth"] == 0 and _state["started"] is not None:
                    _state["seconds"] += time.perf_counter() - _state["started"]

    event.register("numba:compile", _Notice())

    def summary() -> None:
        if not _state["count"]:
            return
        say(f"colorstation: kernels compiled in {_state['seconds']:.0f} s and cached; the next run loads them")

    atexit.register(summary)


def compiled_seconds() -> tuple[int, float]:
    """(kernels compiled at top level, seconds spent compiling) in this process so far."""
    with _lock:
        return _state["count"], _state["seconds"]
