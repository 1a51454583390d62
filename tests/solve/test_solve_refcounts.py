"""The solve's per-pixel functions take no references to the arrays they are passed
(invert.compile_options.NO_REFCOUNTS): each call took and dropped one on each of its 7–10 arrays, an atomic
operation on a counter the kernel's threads share. They must still neither leak nor free what the caller holds."""

from __future__ import annotations

import gc
import sys

import numpy as np
import pytest

from colorstation.solve import falloff_kernels, kernels
from colorstation.solve.falloff_kernels import corrected_targets_kernel, corrected_targets_reference
from colorstation.solve.kernels import predict_on_object, predict_on_object_reference

PER_PIXEL = [falloff_kernels._correct_one, kernels._predict_one]
"""The compiled functions a pixel of the frame solve calls with the frame's arrays."""


@pytest.mark.parametrize("function", PER_PIXEL, ids=lambda f: f.py_func.__name__)
def test_per_pixel_functions_are_compiled_without_reference_counts(function):
    assert function.targetoptions.get("_nrt") is False


def _falloff_args(rng, n):
    """Pixel coordinates (n,), a cubic falloff's terms (10, 3, 3) near the identity and targets (n, 3)."""
    powers = np.array([[i, j] for i in range(4) for j in range(4 - i)], np.int64)
    A = rng.normal(0.0, 0.02, (len(powers), 3, 3))
    A[0] += np.eye(3)
    u, v = rng.uniform(0, 1399, n), rng.uniform(0, 1049, n)
    scale = np.array([700.0, 700.0]), np.array([525.0, 525.0])
    return u, v, *scale, powers, A, np.array([96.4, 100.0, 82.5]), rng.uniform(0.1, 30.0, (n, 3))


def _predict_args(rng, n, m):
    """m hits' rows of n, their pixels of 2n, their LUT_k XYZ (m, 3), ambient (n, 3), g (n,), white, Lab_des."""
    return (
        np.sort(rng.choice(n, m, replace=False)),
        rng.choice(2 * n, m, replace=False),
        rng.uniform(0, 400, (m, 3)),
        rng.uniform(0, 8, (n, 3)),
        rng.uniform(0.02, 0.3, n),
        np.array([96.4, 100.0, 82.5]),
        np.array([55.0, 40.0, -10.0]),
    )


def _predict(args, n):
    out = np.full((2 * n, 3), np.nan, np.float32), np.full(2 * n, np.nan, np.float32)
    predict_on_object(*args, *out)
    return out


def test_the_kernels_still_match_their_references():
    rng = np.random.default_rng(8)
    args = _falloff_args(rng, 400)
    for a, b in zip(corrected_targets_kernel(*args), corrected_targets_reference(*args)):
        np.testing.assert_allclose(a, b, rtol=1e-10)
    args = _predict_args(rng, 300, 120)
    expected = np.full((600, 3), np.nan, np.float32), np.full(600, np.nan, np.float32)
    predict_on_object_reference(*args, *expected)
    for a, b in zip(_predict(args, 300), expected):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-4)


def test_calls_leave_the_arrays_alive_and_leak_nothing(nrt_stats):
    rng = np.random.default_rng(9)
    falloff, predict = _falloff_args(rng, 500), _predict_args(rng, 400, 150)
    first = corrected_targets_kernel(*falloff), _predict(predict, 400)
    held = [a for a in (*falloff, *predict) if isinstance(a, np.ndarray)]
    gc.collect()  # the first call's garbage (a compile's) may still hold some
    before = [sys.getrefcount(a) for a in held]
    allocated = nrt_stats()
    again = [(corrected_targets_kernel(*falloff), _predict(predict, 400)) for _ in range(3)]
    for result in again:  # nothing was freed under the kernels: the same answers each time
        for a, b in zip((*first[0], *first[1]), (*result[0], *result[1])):
            np.testing.assert_array_equal(b, a)
    del again, result, a, b
    gc.collect()
    stats = nrt_stats()
    # a reference taken and not dropped would keep these arrays alive
    assert [sys.getrefcount(a) for a in held] == before
    # the falloff kernel's results (two a call) were allocated by numba and freed with them
    assert stats.alloc - allocated.alloc == stats.free - allocated.free >= 6
