"""The forward tetrahedral interpolation on scalars, for numba kernels: the split's search and fills
call :func:`interpolate`; the nearest fallback's ``forward_jacobian`` takes its tetrahedron from
:func:`tetra_path` (it adds the Jacobian and a look-up-table cell search).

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
def tetra_path(x, y, z):
    """The tetrahedron of the six-tetrahedra rule (eq. 7 read backwards) holding fractional coordinates (x, y, z).

    The path runs 000 → +e_first → +e_first + e_middle → 111 along the axes
    in decreasing order of t (ties to the lower axis). Returns the first and
    last axes as 0/1 masks fx, fy, fz, lx, ly, lz and the sorted t's
    t_a ≥ t_b ≥ t_c, as one flat tuple (numba's parallel loops refuse
    nested ones); the t's by min/max rather than by indexing tuples at run
    time: random pixels make such jumps unpredictable. Every numba
    forward interpolation takes its tetrahedron from here.
    """
    fx = 1.0 if x >= y and x >= z else 0.0
    fy = 1.0 if y > x and y >= z else 0.0
    lx = 1.0 if y > x and z > x else 0.0
    ly = 1.0 if x >= y and z > y else 0.0
    ta, tb, tc = max(x, y, z), max(min(x, y), min(max(x, y), z)), min(x, y, z)
    return fx, fy, 1.0 - fx - fy, lx, ly, 1.0 - lx - ly, ta, tb, tc


@numba.njit(cache=True, inline="always")
def interpolate(n0, n1, n2, XYZ, u0, u1, u2):
    """Tetrahedral interpolation of the grid ``XYZ`` (N_r, N_g, N_b, 3) at (u0, u1, u2): (X, Y, Z).

    ``n0, n1, n2`` are the node axes (N_r,), (N_g,), (N_b,). The path's
    vertices come from :func:`tetra_path`; F = v0 + (v1 − v0)·t_a +
    (v2 − v1)·t_b + (v3 − v2)·t_c.
    """
    i, t0 = locate(n0, u0)
    j, t1 = locate(n1, u1)
    k, t2 = locate(n2, u2)
    fx, fy, fz, lx, ly, lz, ta, tb, tc = tetra_path(t0, t1, t2)
    i1, j1, k1 = i + int(fx), j + int(fy), k + int(fz)  # the path's second vertex
    i2, j2, k2 = i + 1 - int(lx), j + 1 - int(ly), k + 1 - int(lz)  # and its third
    w0, w1, w2 = 1.0 - ta, ta - tb, tb - tc
    x = w0 * XYZ[i, j, k, 0] + w1 * XYZ[i1, j1, k1, 0] + w2 * XYZ[i2, j2, k2, 0] + tc * XYZ[i + 1, j + 1, k + 1, 0]
    y = w0 * XYZ[i, j, k, 1] + w1 * XYZ[i1, j1, k1, 1] + w2 * XYZ[i2, j2, k2, 1] + tc * XYZ[i + 1, j + 1, k + 1, 1]
    z = w0 * XYZ[i, j, k, 2] + w1 * XYZ[i1, j1, k1, 2] + w2 * XYZ[i2, j2, k2, 2] + tc * XYZ[i + 1, j + 1, k + 1, 2]
    return x, y, z
