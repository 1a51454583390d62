"""The search's per-point functions take no references to the arrays they are passed (kernels.NO_REFCOUNTS):
each call's increment and decrement of ~40 arrays' counters, and the barriers they set to the compiler,
were a third of the search's time. They must still neither leak nor free what the kernel holds."""

from __future__ import annotations

import gc
import sys

import numpy as np
import pytest
from test_split_fused import _neighbours
from test_split_kernels import synthetic_lut

from colorstation.split import fused, greedy_fused, kernels
from colorstation.split.fused import kernel_arrays, search_points

PER_POINT = [
    fused._search_chain,
    fused._iterate_point,
    fused._fill_point,
    greedy_fused._greedy_chunk,
    kernels.project_one,
    kernels._dual_value,
    kernels._residual,
    kernels._separates,
]
"""The compiled functions a chain's (or the greedy's chunk's) points call with the LUTs', indexes' and work
arrays."""


@pytest.mark.parametrize("function", PER_POINT, ids=lambda f: f.py_func.__name__)
def test_per_point_functions_are_compiled_without_reference_counts(function):
    assert function.targetoptions.get("_nrt") is False


def test_searches_leave_the_arrays_alive_and_leak_nothing(nrt_stats):
    tetra = synthetic_lut(0), synthetic_lut(1, (9, 7, 8))
    T, g = _neighbours(tetra, 12, seed=11)
    first = search_points(tetra, T, g, 0)
    held = [tetra[0].XYZ, tetra[1].XYZ, tetra[0].packed, tetra[1].index.tetra, T, g]
    gc.collect()  # the first call's garbage (a compile's) may still hold some
    before = [sys.getrefcount(a) for a in held]
    allocated = nrt_stats()
    again = [search_points(tetra, T, g, 0) for _ in range(3)]
    stats = nrt_stats()
    gc.collect()
    # a reference taken and not dropped would keep these arrays (or the kernel's views of them) alive
    assert [sys.getrefcount(a) for a in held] == before
    # every work array the kernel allocated for its chains was freed again
    assert stats.alloc - allocated.alloc == stats.free - allocated.free > 0
    assert stats.mi_alloc - allocated.mi_alloc == stats.mi_free - allocated.mi_free
    for result in again:  # nothing was freed under the kernel: the same splits each time
        for a, b in zip(first, result):
            np.testing.assert_array_equal(b, a)
    assert len(kernel_arrays(tetra)) == 30  # the arrays the kernel tuples per chain
