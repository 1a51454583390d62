"""Compiling on the second core: a helper process compiles a kernel this process will call later.

A first run compiles every kernel on its first call, one after another, on
one core. A command that knows it will call a long compilation late (the
nearest fallback's kernel, half of a first demo's compiling) calls
:func:`start` before anything else: when numba's cache lacks the kernels
for the signatures the command will call, a helper process
(``python -m colorstation.cache.precompile NAME PROVIDER OPTIONS``) compiles
them with ``cache=True`` while this process compiles the ray caster and the
inversion. The call site calls :func:`ready` before its first call, which
waits for the helper; the call then loads the helper's result from numba's
cache (numba writes its index and data files through a temporary file and a
rename, and reads the index afresh at every load, so this process finds the
other's entry).

``PROVIDER`` is ``module:function``, a function of the kernel's package that
returns its ``(dispatcher, signature)`` pairs for ``OPTIONS`` (JSON keyword
arguments). The same function answers in both processes, so the helper
compiles exactly the signatures this process looks up.

Nothing is lost when the helper fails: :func:`ready` says so and the call
compiles here, as without a helper. The helper exits when its parent does
(it watches it), and this process ends a helper still running when it exits
(``atexit``, a KeyboardInterrupt included) or when :data:`WAIT_S` passes.
"""

from __future__ import annotations

import atexit
import importlib
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

from colorstation.cache.kernels import announce_helper, say

WAIT_S = 900.0
"""Longest wait for a helper (s) before it is ended and this process compiles: a first compilation
took up to 221 s on this project's loaded 2-core machine, so this is a hang guard, not a budget."""
PARENT_POLL_S = 0.5
"""How often the helper checks that its parent still runs (s)."""

_lock = threading.Lock()
_helpers: dict[str, _Helper] = {}
_finished = {"seconds": 0.0, "cpu_seconds": 0.0}


class _Helper:
    """One running helper process: what it compiles (for messages), its stderr file, start time and
    the provider of what this process compiles while it waits (or None)."""

    def __init__(self, what: str, process: subprocess.Popen, log, started: float, meanwhile: str | None):
        self.what, self.process, self.log, self.started, self.meanwhile = what, process, log, started, meanwhile

    def stop(self) -> None:
        """End the process if it still runs, and reap it."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.log.close()

    def error_tail(self, lines: int = 3) -> str:
        """The last lines of the helper's stderr, for the fallback message."""
        self.log.seek(0)
        text = self.log.read().decode("utf-8", "replace").strip().splitlines()
        return " | ".join(text[-lines:]) if text else f"exit status {self.process.returncode}"


def cores() -> int:
    """CPUs this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def kernels_of(provider: str, options: dict) -> list[tuple]:
    """The ``(dispatcher, signature)`` pairs ``provider`` (``module:function``) returns for ``options``."""
    module, _, function = provider.partition(":")
    return list(getattr(importlib.import_module(module), function)(**options))


def is_cached(dispatcher, signature: tuple) -> bool:
    """Whether numba's cache holds ``dispatcher`` compiled for ``signature`` (a tuple of numba types) on
    this machine and for the current source.

    numba has no public call for this; its cache's own index is read (empty when the source
    changed), and anything unexpected reads as not cached (a helper then finds the kernel in the
    cache and exits). The index keys' CPU part is not compared: that would initialise numba's
    CPU target here first (~0.5 s), delaying the helper; a cache copied from another CPU reads as
    cached, and the call then compiles here, as without a helper.
    """
    try:
        index = dispatcher._cache._cache_file._load_index()
        return any(key[0] == tuple(signature) for key in index)
    except Exception:
        return False


def start(name: str, provider: str, options: dict, what: str, meanwhile: str | None = None) -> bool:
    """Start helper ``name`` compiling ``provider``'s kernels for ``options`` unless they are cached.

    ``what`` names them in the messages on stderr; ``meanwhile`` (``module:function``, no options)
    provides kernels this process compiles if :func:`ready` has to wait for the helper. Returns
    whether a helper was started: not when everything is cached, the machine has one core, or
    helper ``name`` already runs.
    """
    with _lock:
        if name in _helpers or cores() < 2:
            return False
    if all(is_cached(d, sig) for d, sig in kernels_of(provider, options)):
        return False
    log = tempfile.TemporaryFile()
    argv = [sys.executable, "-m", __name__, name, provider, json.dumps(options), str(os.getpid())]
    try:
        process = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=log)
    except OSError:
        log.close()
        return False
    with _lock:
        _helpers[name] = _Helper(what, process, log, time.perf_counter(), meanwhile)
    announce_helper(f"colorstation: compiling {what} in a second process (pid {process.pid}) meanwhile")
    return True


def ready(name: str) -> bool:
    """Wait for helper ``name`` if one was started; True when it compiled, False when the caller compiles.

    Called before the first call of the helper's kernels; without a helper it returns at once.
    """
    with _lock:
        helper = _helpers.pop(name, None)
    if helper is None:
        return False
    if helper.process.poll() is None:
        say(f"colorstation: waiting for the second process to finish compiling {helper.what} …")
        if helper.meanwhile is not None:
            for dispatcher, signature in kernels_of(helper.meanwhile, {}):
                dispatcher.compile(tuple(signature))  # needed next; this core would idle otherwise
    try:
        report, _ = helper.process.communicate(timeout=WAIT_S)
        code = helper.process.returncode
    except subprocess.TimeoutExpired:
        code = None
    if code == 0:
        helper.log.close()
        _record(helper, report)
        return True
    reason = f"still running after {WAIT_S:.0f} s" if code is None else helper.error_tail()
    helper.stop()
    say(f"colorstation: the second process did not compile {helper.what} ({reason}); compiling it here")
    return False


def stop_all() -> None:
    """End every helper still running (at exit: a helper whose kernel was not needed, or an interrupt)."""
    with _lock:
        helpers = list(_helpers.values())
        _helpers.clear()
    for helper in helpers:
        helper.stop()


def helper_seconds() -> tuple[float, float]:
    """(wall, CPU) seconds of the helpers that finished compiling, in this process's lifetime."""
    with _lock:
        return _finished["seconds"], _finished["cpu_seconds"]


def _record(helper: _Helper, report: bytes) -> None:
    """Count a finished helper's wall time and the CPU time it reported (its last line, ``cpu_s N``)."""
    words = report.decode("ascii", "replace").split()
    cpu = float(words[-1]) if words[-2:-1] == ["cpu_s"] else 0.0
    with _lock:
        _finished["seconds"] += time.perf_counter() - helper.started
        _finished["cpu_seconds"] += cpu


atexit.register(stop_all)


def _watch_parent(parent: int) -> None:
    """Exit this helper when ``parent`` has gone (its pid is no longer our parent's)."""
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != parent:
            os._exit(3)


def main(argv: list[str]) -> int:
    """The helper: compile (and so cache) every kernel of ``PROVIDER`` for ``OPTIONS``.

    argv = (NAME, PROVIDER, OPTIONS as JSON, the parent's pid); NAME is there for ``ps``.
    """
    _, provider, options, parent = argv
    threading.Thread(target=_watch_parent, args=(int(parent),), daemon=True).start()
    for dispatcher, signature in kernels_of(provider, json.loads(options)):
        dispatcher.compile(tuple(signature))
    print(f"cpu_s {time.process_time():.3f}", flush=True)  # for the caller's summary (_record)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
