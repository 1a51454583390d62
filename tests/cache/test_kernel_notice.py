"""The first kernel compilation of a process is announced on stderr, once; cached kernels say nothing."""

import os
import subprocess
import sys

from colorstation.cache.kernels import MESSAGE, numba_cache_text

SCRIPT = """
import numba
from colorstation.cache.kernels import announce_compilation, compiled_seconds
announce_compilation()
announce_compilation()  # a second call installs nothing more

@numba.njit
def twice(x):
    return 2 * x

@numba.njit
def thrice(x):
    return 3 * x

assert twice(2) == 4 and thrice(2.0) == 6.0
count, seconds = compiled_seconds()
print(count, seconds > 0)
"""


def test_compilation_is_announced_once_with_a_summary():
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["2", "True"]
    assert done.stderr.count("compiling kernels, once") == 1
    assert MESSAGE.format(where=numba_cache_text()) in done.stderr
    assert "kernels compiled in" in done.stderr.splitlines()[-1]


def test_nothing_is_printed_without_a_compilation():
    code = "from colorstation.cache.kernels import announce_compilation; announce_compilation()"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=240)
    assert done.returncode == 0 and done.stderr == ""


def test_the_notice_names_numba_cache_directory(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "kernels"))
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=240, env=env)
    assert done.returncode == 0, done.stderr
    assert f"numba keeps them in {tmp_path / 'kernels'}," in done.stderr
