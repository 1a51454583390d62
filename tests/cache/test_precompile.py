"""A helper process compiles a kernel ahead (cache.precompile): the caller then loads it from numba's
cache; a helper that fails leaves the compilation to the caller; no helper outlives its parent.

Each case runs in a fresh interpreter with its own numba cache and a two-line kernel module, so that
nothing is compiled or cached before it starts and the compilations take a fraction of a second.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from colorstation.cache.precompile import cores

pytestmark = pytest.mark.skipif(cores() < 2, reason="a helper process is only started with two or more CPUs")

KERNEL_MODULE = """
import os
import sys
import time

import numba


@numba.njit(cache=True)
def twice(x):
    return 2.0 * x


def in_helper():
    main = sys.modules["__main__"]
    return getattr(main.__spec__, "name", None) == "colorstation.cache.precompile"


@numba.njit(cache=True)
def thrice(x):
    return 3.0 * x


def later():
    return [(thrice, (numba.float64,))]


def kernels(mode="ok"):
    if in_helper() and mode in ("hang", "slow"):
        time.sleep(600 if mode == "hang" else 3)
    # "broken": the helper is asked for a signature that does not type (2.0 * a string)
    return [(twice, (numba.types.unicode_type,) if mode == "broken" else (numba.float64,))]
"""


def _run(tmp_path: Path, script: str, timeout: float = 240) -> subprocess.CompletedProcess:
    (tmp_path / "tinykernel.py").write_text(KERNEL_MODULE)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYTHONPATH=str(tmp_path))
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)], env=env, capture_output=True, text=True, timeout=timeout
    )


def _gone(pid: int) -> bool:
    """Whether process ``pid`` has ended (a zombie left for a container's init counts as ended)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    status = Path(f"/proc/{pid}/status")
    return status.is_file() and "State:\tZ" in status.read_text()


def test_the_helper_compiles_and_the_caller_loads_its_result(tmp_path):
    done = _run(
        tmp_path,
        """
        from colorstation.cache import precompile
        from colorstation.cache.kernels import announce_compilation, compiled_seconds

        announce_compilation()
        started = precompile.start("tiny", "tinykernel:kernels", {}, "the tiny kernel")
        compiled_there = precompile.ready("tiny")
        import tinykernel

        assert tinykernel.twice(2.0) == 4.0
        print(started, compiled_there, compiled_seconds()[0], sum(tinykernel.twice.stats.cache_hits.values()))
        print(precompile.start("tiny", "tinykernel:kernels", {}, "the tiny kernel"))  # cached now: no helper
        """,
    )
    assert done.returncode == 0, done.stderr
    started, compiled_there, compiled_here, hits, again = done.stdout.split()
    assert (started, compiled_there, again) == ("True", "True", "False")
    assert compiled_here == "0" and hits == "1"  # loaded from the helper's cache entry, not compiled here
    assert "compiling kernels, once" in done.stderr
    assert "compiling the tiny kernel in a second process" in done.stderr
    assert "of CPU) in a second process meanwhile" in done.stderr.splitlines()[-1]


def test_a_failing_helper_leaves_the_compilation_to_the_caller(tmp_path):
    done = _run(
        tmp_path,
        """
        from colorstation.cache import precompile
        from colorstation.cache.kernels import announce_compilation, compiled_seconds
        import tinykernel

        announce_compilation()
        started = precompile.start("tiny", "tinykernel:kernels", {"mode": "broken"}, "the tiny kernel")
        compiled_there = precompile.ready("tiny")
        assert tinykernel.twice(3.0) == 6.0
        print(started, compiled_there, compiled_seconds()[0])
        """,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "False", "1"]  # compiled here after the helper failed
    assert "the second process did not compile the tiny kernel" in done.stderr
    assert "compiling it here" in done.stderr


def test_a_helper_still_running_is_ended_when_the_caller_exits(tmp_path):
    done = _run(
        tmp_path,
        """
        from colorstation.cache import precompile

        precompile.start("tiny", "tinykernel:kernels", {"mode": "hang"}, "the tiny kernel")
        print(precompile._helpers["tiny"].process.pid)
        """,
    )
    assert done.returncode == 0, done.stderr
    assert _gone(int(done.stdout))


def test_a_helper_exits_when_its_parent_is_killed(tmp_path):
    done = _run(
        tmp_path,
        """
        import os, signal
        from colorstation.cache import precompile

        precompile.start("tiny", "tinykernel:kernels", {"mode": "hang"}, "the tiny kernel")
        print(precompile._helpers["tiny"].process.pid, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)  # no atexit: the helper must notice by itself
        """,
    )
    assert done.returncode == -signal.SIGKILL
    pid = int(done.stdout)
    deadline = time.monotonic() + 30
    while not _gone(pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _gone(pid), f"helper {pid} outlived its parent"


def test_the_caller_compiles_what_it_needs_next_while_it_waits(tmp_path):
    done = _run(
        tmp_path,
        """
        from colorstation.cache import precompile
        import tinykernel

        precompile.start("tiny", "tinykernel:kernels", {"mode": "slow"}, "the tiny kernel", "tinykernel:later")
        compiled_there = precompile.ready("tiny")
        print(compiled_there, len(tinykernel.thrice.signatures), len(tinykernel.twice.signatures))
        """,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "1", "0"]  # thrice compiled here while waiting; twice is the helper's
    assert "waiting for the second process" in done.stderr
