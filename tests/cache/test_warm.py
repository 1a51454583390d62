"""The recorded kernel list (cache.warm): signatures read back from numba's cache index parse to the same
types, and a fresh cache compiles the listed kernels in a pool of processes, reporting a stale line
instead of failing.

The compiling cases run in a fresh interpreter with its own numba cache and a tiny kernel package, so
nothing is compiled or cached before they start and the compilations take a fraction of a second.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest

from colorstation.cache.warm import parse_signature, read_list, signature_text, write_list

KERNELS = """
import numba


@numba.njit(cache=True)
def twice(x):
    return 2.0 * x


@numba.njit(cache=True)
def pick(values, which):
    return values[which]


@numba.njit
def uncached(x):
    return x
"""


@pytest.mark.parametrize(
    "arguments",
    [
        (1.0,),
        (np.zeros((2, 3)), 3, True),
        (np.zeros(4, np.int32)[::2], (np.zeros(2), np.zeros((1, 1), np.float32))),
    ],
    ids=["scalar", "array-int-bool", "strided-and-tuple"],
)
def test_a_signature_reads_back_as_the_same_types(arguments):
    signature = tuple(numba.typeof(a) for a in arguments)
    assert parse_signature(signature_text(signature)) == signature


def test_literals_read_back_as_literals():
    signature = (numba.types.literal(1), numba.types.literal(False), numba.types.Tuple((numba.float64, numba.int64)))
    text = signature_text(signature)
    assert "Literal[int](1)" in text
    assert parse_signature(text) == signature


def test_a_typed_signature_keeps_its_return_type():
    typed = numba.float64(numba.types.Array(numba.float64, 1, "C", readonly=True))
    parsed = parse_signature(signature_text(typed))
    assert parsed.args == typed.args and parsed.return_type == numba.float64


def test_a_garbled_signature_says_what_it_read():
    with pytest.raises(ValueError, match=r"not a numba signature: .Array\(float64, 2, 'C'. \("):
        parse_signature("Array(float64, 2, 'C'")


def test_the_list_reads_back_what_was_written_and_names_a_bad_line(tmp_path):
    array = "Array(float64, 1, 'C', False, aligned=True)"
    rows = [("pkg.mod", "twice", "(float64,)"), ("pkg.mod", "pick", f"({array}, int64)")]
    path = tmp_path / "kernels.txt"
    write_list(path, rows)
    assert path.read_text().startswith("#")
    assert read_list(path) == rows
    assert read_list(tmp_path / "missing.txt") == []
    path.write_text("pkg.mod twice (float64,)\n")
    with pytest.raises(ValueError, match=r"kernels.txt:1: expected module<TAB>attribute<TAB>signature"):
        read_list(path)


def _run(tmp_path: Path, script: str, cache: str) -> dict:
    package = tmp_path / "tinykernels"
    package.mkdir(exist_ok=True)
    (package / "__init__.py").write_text("")
    (package / "kern.py").write_text(KERNELS)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / cache), PYTHONPATH=str(tmp_path))
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)],
        capture_output=True,
        text=True,
        timeout=240,
        env=env,
        cwd=tmp_path,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_recorded_kernels_compile_once_in_a_fresh_cache_and_a_stale_line_is_reported(tmp_path):
    recorded = _run(
        tmp_path,
        """
        import json
        import numpy as np
        from tinykernels.kern import pick, twice, uncached
        from colorstation.cache.warm import record, write_list
        twice(1.0); pick(np.arange(3.0), 1); uncached(1)
        rows = record("tinykernels")
        write_list("kernels.txt", rows + [("tinykernels.kern", "gone", "(float64,)")])
        print(json.dumps(rows))
        """,
        "first-cache",
    )
    assert [(m, a) for m, a, _ in recorded] == [("tinykernels.kern", "pick"), ("tinykernels.kern", "twice")]
    warmed = _run(
        tmp_path,
        """
        import json
        from colorstation.cache.precompile import is_cached
        from colorstation.cache.warm import parse_signature, read_list, warm
        from tinykernels.kern import pick, twice
        rows, lines = read_list("kernels.txt"), []
        before = [is_cached(k, parse_signature(s)) for k, (_, _, s) in zip((pick, twice), rows)]
        compiled, _ = warm(rows, processes=2, say=lines.append)
        after = [is_cached(k, parse_signature(s)) for k, (_, _, s) in zip((pick, twice), rows)]
        again, _ = warm(rows, processes=2, say=lines.append)
        print(json.dumps({"before": before, "after": after, "compiled": compiled, "again": again, "lines": lines}))
        """,
        "second-cache",
    )
    assert warmed["before"] == [False, False] and warmed["after"] == [True, True]
    assert warmed["compiled"] == 2 and warmed["again"] == 0  # the second time everything loads
    assert len(warmed["lines"]) == 2 and all("tinykernels.kern.gone" in line for line in warmed["lines"])
    assert "no such kernel" in warmed["lines"][0]
