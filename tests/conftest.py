import os
import subprocess
import sys
from pathlib import Path

import pytest

# Qt tests run offscreen on every machine (CI has no display).
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

# The user cache (colorstation.cache) goes to a directory of this test session, not the home directory.
if "COLORSTATION_CACHE" not in os.environ:
    import atexit
    import shutil
    import tempfile

    _cache = tempfile.mkdtemp(prefix="colorstation-test-cache-")
    os.environ["COLORSTATION_CACHE"] = _cache
    atexit.register(shutil.rmtree, _cache, True)

# --doctest-modules would collect each directory's conftest.py as a module named "conftest"; two
# of them in one run (`pytest tests/gui tests/schema`) then clash. They hold fixtures, not doctests.
collect_ignore_glob = ["*/conftest.py"]


KERNELS = Path(__file__).with_name("numba_kernels.txt")
"""The kernel signatures a whole run compiles (colorstation.cache.warm; docs/formats.md)."""
WARM_TIMEOUT_S = 900.0
"""Hang guard of the up-front compilation (s); past it the workers compile what they call, as without it."""


def _whole_run_on_workers(config) -> bool:
    """Whether this is the xdist controller of a run of the whole suite on two or more workers: the
    only run in which two processes would compile the same kernels (a selection compiles only its own)."""
    if hasattr(config, "workerinput") or config.pluginmanager.getplugin("dsession") is None:
        return False
    if len(config.getoption("tx", None) or []) < 2 or config.getoption("collectonly", False):
        return False
    selected = config.getoption("keyword", "") or config.getoption("markexpr", "") or config.getoption("lf", False)
    return config.args_source == pytest.Config.ArgsSource.TESTPATHS and not selected


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    """Compile the listed kernels once, on every core, before xdist starts the workers (its own
    sessionstart is trylast); they then load them from numba's cache instead of each compiling them."""
    config = session.config
    if not _whole_run_on_workers(config) or not KERNELS.exists():
        return
    say = config.pluginmanager.getplugin("terminalreporter")
    say = say.write_line if say is not None else print
    say("colorstation: compiling the suite's listed numba kernels on every core before the workers start …")
    argv = [sys.executable, "-m", "colorstation.cache.warm", "compile", str(KERNELS)]
    try:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=WARM_TIMEOUT_S, check=False)
        lines = (done.stdout + done.stderr).strip().splitlines()
    except subprocess.TimeoutExpired:
        lines = [f"colorstation: the up-front compilation ran past {WARM_TIMEOUT_S:.0f} s; the workers compile"]
    for line in lines[-12:]:
        say(line)
