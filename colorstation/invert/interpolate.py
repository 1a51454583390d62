"""The forward tetrahedral interpolation on scalars, for numba kernels (the split's search and fills).

The same value as :func:`colorstation.invert.forward` (the six-tetrahedra
rule is continuous, so how ties between orderings are broken does not
matter), without its temporaries: an array allocated per call cost more
than the interpolation. Inlined into each kernel that calls it.
"""

from __future__ import annotations

import numba


@numba.njit(cache=True, inline="always")
def locate(axis, x):
    """Cell index and fractional coordinate t of x on a strictly increasing node axis (n,), x clipped to it."""
    n = axis.shape[0]
    x = min(max(x, axis[0]), axis[n - 1])
    lo, hi = 0, n - 2
    while lo < hi:  # last cell whose lower node is ≤ x
        mid = (lo + hi + 1) // 2
        if axis[mid] <= x:
            lo = mid
        else:
            hi = mid - 1
    return lo, (x - axis[lo]) / (axis[lo + 1] - axis[lo])


@numba.njit(cache=True, inline="always")
def interpolate(n0, n1, n2, XYZ, u0, u1, u2):
    """Tetrahedral interpolation of the grid ``XYZ`` (N_r, N_g, N_b, 3) at (u0, u1, u2): (X, Y, Z).

    ``n0, n1, n2`` are the node axes (N_r,), (N_g,), (N_b,). Eq. 7 read
    backwards: the path runs 000 → +e_a0 → +e_a0 + e_a1 → 111 in decreasing
    order of the fractional coordinates t, with weights 1 − t_a0,
    t_a0 − t_a1, t_a1 − t_a2, t_a2.
    """
    i, t0 = locate(n0, u0)
    j, t1 = locate(n1, u1)
    k, t2 = locate(n2, u2)
    a0, a1, a2 = 0, 1, 2  # sort the axes by t, largest first
    ta, tb, tc = t0, t1, t2
    if tb > ta:
        a0, a1, ta, tb = a1, a0, tb, ta
    if tc > tb:
        a1, a2, tb, tc = a2, a1, tc, tb
        if tb > ta:
            a0, a1, ta, tb = a1, a0, tb, ta
    i1, j1, k1 = i + (a0 == 0), j + (a0 == 1), k + (a0 == 2)  # the path's second vertex
    i2, j2, k2 = i1 + (a1 == 0), j1 + (a1 == 1), k1 + (a1 == 2)  # and its third
    w0, w1, w2 = 1.0 - ta, ta - tb, tb - tc
    x = w0 * XYZ[i, j, k, 0] + w1 * XYZ[i1, j1, k1, 0] + w2 * XYZ[i2, j2, k2, 0] + tc * XYZ[i + 1, j + 1, k + 1, 0]
    y = w0 * XYZ[i, j, k, 1] + w1 * XYZ[i1, j1, k1, 1] + w2 * XYZ[i2, j2, k2, 1] + tc * XYZ[i + 1, j + 1, k + 1, 1]
    z = w0 * XYZ[i, j, k, 2] + w1 * XYZ[i1, j1, k1, 2] + w2 * XYZ[i2, j2, k2, 2] + tc * XYZ[i + 1, j + 1, k + 1, 2]
    return x, y, z
