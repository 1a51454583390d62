"""The nearest kernel's per-pixel functions take no references to the arrays they are passed
(invert.compile_options.NO_REFCOUNTS): each call's atomic increment and decrement of ~10 shared counters was a
quarter of a random pixel's time. They must still neither leak nor free what the caller holds."""

from __future__ import annotations

import gc
import sys

import numpy as np
import pytest

from colorstation.bench.nearest import random_pixels, synthetic_tetra
from colorstation.fallback.nearest import kernels, lookup
from colorstation.fallback.nearest.index import nearest_index
from colorstation.fallback.nearest.search import nearest_with_delta_E

PER_PIXEL = [kernels._nearest_block, kernels.gauss_newton, kernels.objective_at, lookup.best_candidate]
"""The compiled functions a pixel calls with the LUT's arrays."""


@pytest.mark.parametrize("function", PER_PIXEL, ids=lambda f: f.py_func.__name__)
def test_per_pixel_functions_are_compiled_without_reference_counts(function):
    assert function.targetoptions.get("_nrt") is False
    # fast arithmetic that keeps NaN and ∞, and reassociation only below the block's test of a pixel's
    # finiteness: the unusable-pixel tests (tests/fallback/test_nearest.py) rely on it
    flags = function.targetoptions.get("fastmath")
    assert "contract" in flags and not flags & {"fast", "nnan", "ninf"}
    assert ("reassoc" in flags) == (function is not kernels._nearest_block)


def test_calls_leave_the_arrays_alive_and_leak_nothing():
    tetra = synthetic_tetra()
    targets, pixels = random_pixels(tetra, 300, seed=5)
    first = nearest_with_delta_E(tetra, targets, pixels)
    index = nearest_index(tetra, pixels.XYZ_n)
    held = [index.XYZ, index.box, *index.grid, *index.candidates]
    gc.collect()  # the first call's garbage (a compile's, the indices' build) may still hold some
    before = [sys.getrefcount(a) for a in held]
    again = [nearest_with_delta_E(tetra, targets, pixels) for _ in range(3)]
    gc.collect()
    # a reference taken and not dropped would keep the kernel's views of these arrays (and so them) alive
    assert [sys.getrefcount(a) for a in held] == before
    for result in again:  # nothing was freed under the kernel: the same answers each time
        for a, b in zip(first, result):
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)
