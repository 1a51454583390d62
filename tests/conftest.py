import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

# Qt tests run offscreen on every machine (CI has no display).
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

# The user cache (colorstation.cache) goes to a directory of this test session, not the home directory.
if "COLORSTATION_CACHE" not in os.environ:
    import atexit
    import shutil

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


_warming: dict = {}
"""The up-front compilation's process and output file, from the session's start to its test loop."""


def _say(config):
    reporter = config.pluginmanager.getplugin("terminalreporter")
    return reporter.write_line if reporter is not None else print


def pytest_sessionstart(session):
    """Start compiling the listed kernels once, on every core, while xdist starts the workers and they
    collect; the test loop waits for it (:func:`pytest_runtestloop`), so the workers then load every
    listed kernel from numba's cache instead of each compiling the ones it meets, and pytest's own
    time of the run counts the compilation."""
    config = session.config
    if not _whole_run_on_workers(config) or not KERNELS.exists():
        return
    _say(config)("colorstation: compiling the suite's listed numba kernels on every core before the tests run …")
    output = tempfile.TemporaryFile("w+")
    argv = [sys.executable, "-m", "colorstation.cache.warm", "compile", str(KERNELS)]
    _warming["process"] = subprocess.Popen(argv, stdout=output, stderr=subprocess.STDOUT, text=True)
    _warming["output"] = output


@pytest.hookimpl(tryfirst=True)
def pytest_runtestloop(session):
    """Wait for the up-front compilation before xdist's loop hands the workers their tests."""
    process, output = _warming.pop("process", None), _warming.pop("output", None)
    if process is None:
        return
    try:
        process.wait(timeout=WARM_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
        output.write(f"colorstation: the up-front compilation ran past {WARM_TIMEOUT_S:.0f} s; the workers compile\n")
    output.seek(0)
    for line in output.read().strip().splitlines()[-12:]:
        _say(session.config)(line)
    output.close()


@pytest.fixture
def nrt_stats():
    """numba's allocation counts on for the test (NUMBA_NRT_STATS=1 does it for a whole process): yields
    ``rtsys.get_allocation_stats``, for the refcount tests of the kernels compiled without reference counts."""
    from numba.core.runtime import _nrt_python, rtsys

    was = _nrt_python.memsys_stats_enabled()
    _nrt_python.memsys_enable_stats()
    yield rtsys.get_allocation_stats
    if not was:
        _nrt_python.memsys_disable_stats()
