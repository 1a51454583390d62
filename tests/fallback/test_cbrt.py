"""The nearest kernels' inlined cube root against its numpy reference (np.cbrt), over the whole range."""

from __future__ import annotations

import numba as nb
import numpy as np

from colorstation.fallback.nearest.cbrt import CBRT_FLOOR, CBRT_LIMIT, cbrt_pair, cbrt_pair_numpy
from colorstation.fallback.nearest.lab import LAB_EPSILON
from colorstation.fallback.nearest.model import _f_lab

CBRT_RTOL = 1e-15
"""Largest relative error of the inlined root and its derivative against np.cbrt."""


@nb.njit(cache=True)
def _roots(t):
    """cbrt_pair and _f_lab at every t: (∛t, d∛t/dt, f(t), f'(t)), each (n,)."""
    c, dc, f, df = np.empty_like(t), np.empty_like(t), np.empty_like(t), np.empty_like(t)
    for i in range(t.size):
        c[i], dc[i] = cbrt_pair(t[i])
        f[i], df[i] = _f_lab(t[i])
    return c, dc, f, df


def _edges() -> np.ndarray:
    """Powers of two and their neighbours (the start's bit pattern changes there), the range's ends."""
    p = 2.0 ** np.arange(-1000, 1001)
    ends = [CBRT_FLOOR, CBRT_LIMIT, LAB_EPSILON, 1.0, 8.0, 27.0]
    return np.concatenate([p, np.nextafter(p, 0), np.nextafter(p, np.inf), ends, np.nextafter(ends, np.inf)])


def test_cube_root_is_np_cbrt_to_full_precision():
    """Against np.cbrt (the numpy reference) and against the root in extended precision (the truth: the
    reference's derivative 1 / (3 c²) rounds three more times, so it is compared within twice the tolerance)."""
    rng = np.random.default_rng(3)
    domain = np.exp(rng.uniform(np.log(LAB_EPSILON), np.log(4.0), 1_000_000))  # what f(t) sees
    wide = 2.0 ** rng.uniform(-1000, 1000, 200_000)
    truth_rtol = CBRT_RTOL + 4.0 * float(np.finfo(np.longdouble).eps)  # where longdouble is double, its own error
    for t in (domain, wide, _edges()):
        c, d = _roots(t)[:2]
        c_ref, d_ref = cbrt_pair_numpy(t)
        assert np.max(np.abs(c / c_ref - 1.0)) <= CBRT_RTOL
        assert np.max(np.abs(d / d_ref - 1.0)) <= 2.0 * CBRT_RTOL
        c_true = np.cbrt(t.astype(np.longdouble))
        assert np.max(np.abs(c / c_true - 1.0)) <= truth_rtol
        assert np.max(np.abs(d * (3.0 * c_true * c_true) - 1.0)) <= truth_rtol


def test_outside_the_inlined_range_np_cbrt_answers():
    t = np.array([CBRT_FLOOR / 4, 5e-324, 2.0**1020, np.finfo(float).max, np.inf])
    c = _roots(t)[0]
    assert np.array_equal(c, np.cbrt(t))


def test_f_lab_both_segments():
    """f(t) of CIE 1976 with its derivative: the cube root above LAB_EPSILON, the line below, NaN stays NaN."""
    t = np.concatenate([np.linspace(-0.1, 2.0, 200_001), [LAB_EPSILON, np.nextafter(LAB_EPSILON, 1.0), np.nan]])
    f, d = _roots(t)[2:]
    above = t > LAB_EPSILON
    kappa = 841.0 / 108.0
    f_ref = np.where(above, np.cbrt(np.abs(t)), kappa * t + 16.0 / 116.0)
    d_ref = np.where(above, 1.0 / (3.0 * np.cbrt(np.abs(t)) ** 2), kappa)
    assert np.allclose(f[:-1], f_ref[:-1], rtol=CBRT_RTOL, atol=0.0)
    assert np.allclose(d[:-1], d_ref[:-1], rtol=2.0 * CBRT_RTOL, atol=0.0)
    assert abs(f[-3] - f[-2]) < 1e-15  # continuous at the threshold
    assert np.isnan(f[-1])
