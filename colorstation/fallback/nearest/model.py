"""The per-pixel model of the nearest fallback, on scalars, for the numba kernels.

Pixel i shows, for node coordinates u, the colour (transport.py, eq. 4–5)

    XYZ_i(u) = g_i · F(u) + XYZ_amb,i,

F the tetrahedral interpolation of the LUT (invert/forward.py), and eq. 14
minimises E_i(u) = ΔE(Lab(XYZ_i(u); XYZ_n), Lab_des,i) = ‖r_i(u)‖, r the
residual of colorstation.fallback.nearest.lab (Lab − Lab_des for CIE 1976).

Everything here is inlined into the kernels and works on scalars and
tuples (3-vectors; 3×3 matrices as three columns or three rows, as named),
so that the per-pixel loops make no array views and no reference counts,
and has few data-dependent branches (the cell comes from a look-up table,
the tetrahedron from the ranks of t), because random pixels make such
branches unpredictable.

``grid`` = (nodes (3, N_max), inv_width (3, N_max − 1), counts (3,) int64,
lookup (3, LOOKUP) int32, lookup_scale (3,)) and ``XYZ`` is the LUT
flattened C-order, (N_r·N_g·N_b·3,); see gamut_index.kernel_grid.
``pixel`` = (g, ambient 3-tuple, Lab_des 3-tuple, 1 / XYZ_n 3-tuple, metric 0 | 1).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numba import types
from numba.extending import overload

from colorstation.fallback.nearest.cbrt import cbrt_pair
from colorstation.fallback.nearest.lab import FD_STEP, LAB_EPSILON, LAB_KAPPA, residual_CIE2000
from colorstation.invert.interpolate import tetra_path

LOOKUP = 1024
"""Entries per axis of the cell look-up table: table[j] is the cell holding the lower
edge of the j-th of LOOKUP equal slices of the node range; a short forward scan
finishes the search (slices holding a node are a few percent)."""


@nb.njit(cache=True, inline="always", error_model="numpy")
def _cell(grid, a, x):
    """Cell i (largest with nodes[a, i] ≤ x, at most N_a − 2) and t ∈ [0, 1] of x clipped to the nodes."""
    nodes, inv_width, counts, lookup, lookup_scale = grid
    lo, hi, last = nodes[a, 0], nodes[a, counts[a] - 1], counts[a] - 2
    x = lo if not x >= lo else (hi if x > hi else x)  # NaN to the lowest node
    i = lookup[a, min(int((x - lo) * lookup_scale[a]), LOOKUP - 1)]
    while i < last and x >= nodes[a, i + 1]:
        i += 1
    t = (x - nodes[a, i]) * inv_width[a, i]
    return i, (1.0 if x >= hi else t)


@nb.njit(cache=True, inline="always", error_model="numpy")
def forward_jacobian(grid, XYZ, u):
    """F(u) (3-tuple), dF/du as three columns, the fractional coordinates t (eq. 7 read backwards), the
    index in XYZ of the cell's vertex 000 and the cell's inverse widths w = dt/du (3-tuple).

    The tetrahedron runs from the cell's vertex 000 along the axes in
    decreasing order of t (ties to the lower axis); F is continuous, so the
    tie rule of invert/forward.py gives the same value. The Jacobian is that
    tetrahedron's (one-sided on its faces). The tetrahedron is
    invert/interpolate.tetra_path's, as 0/1 masks (first f*, middle m*, last
    l* axis); the cell comes from the look-up table, not a bisection.
    """
    counts, inv_width = grid[2], grid[1]
    i0, x = _cell(grid, 0, u[0])
    i1, y = _cell(grid, 1, u[1])
    i2, z = _cell(grid, 2, u[2])
    fx, fy, fz, lx, ly, lz, ta, tb, tc = tetra_path(x, y, z)
    mx, my, mz = 1.0 - fx - lx, 1.0 - fy - ly, 1.0 - fz - lz
    s0, s1 = 3 * counts[1] * counts[2], 3 * counts[2]  # strides of the r and g axes in XYZ
    v0 = (i0 * counts[1] + i1) * counts[2] * 3 + i2 * 3
    v3 = v0 + s0 + s1 + 3
    v1 = v0 + int(fx * s0 + fy * s1 + fz * 3)
    v2 = v3 - int(lx * s0 + ly * s1 + lz * 3)
    d0 = (XYZ[v1] - XYZ[v0], XYZ[v1 + 1] - XYZ[v0 + 1], XYZ[v1 + 2] - XYZ[v0 + 2])
    d1 = (XYZ[v2] - XYZ[v1], XYZ[v2 + 1] - XYZ[v1 + 1], XYZ[v2 + 2] - XYZ[v1 + 2])
    d2 = (XYZ[v3] - XYZ[v2], XYZ[v3 + 1] - XYZ[v2 + 1], XYZ[v3 + 2] - XYZ[v2 + 2])
    F = (
        XYZ[v0] + d0[0] * ta + d1[0] * tb + d2[0] * tc,
        XYZ[v0 + 1] + d0[1] * ta + d1[1] * tb + d2[1] * tc,
        XYZ[v0 + 2] + d0[2] * ta + d1[2] * tb + d2[2] * tc,
    )
    w = (inv_width[0, i0], inv_width[1, i1], inv_width[2, i2])
    return (
        F,
        (
            _edge(w[0], fx, mx, lx, d0, d1, d2),
            _edge(w[1], fy, my, ly, d0, d1, d2),
            _edge(w[2], fz, mz, lz, d0, d1, d2),
        ),
        (x, y, z),
        v0,
        w,
    )


@nb.njit(cache=True, inline="always", error_model="numpy")
def _edge(w, first, middle, last, d0, d1, d2):
    """dF/du_a: the tetrahedron's edge along axis a (the first, middle or last, masks 0/1) times 1 / cell width."""
    return (
        w * (first * d0[0] + middle * d1[0] + last * d2[0]),
        w * (first * d0[1] + middle * d1[1] + last * d2[1]),
        w * (first * d0[2] + middle * d1[2] + last * d2[2]),
    )


@nb.njit(cache=True, inline="always", error_model="numpy")
def _f_lab(t):
    """CIE 1976 f(t) and df/dt (the cube root without libm: cbrt.cbrt_pair)."""
    if t > LAB_EPSILON:
        return cbrt_pair(t)
    return LAB_KAPPA * t + 16.0 / 116.0, LAB_KAPPA


@nb.njit(cache=True, inline="always", error_model="numpy")
def lab_jacobian(X, inv_white):
    """CIE 1976 L*a*b* of absolute XYZ (3-tuple), inv_white = 1 / XYZ_n, and d = (df_x/dX, df_y/dY, df_z/dZ).

    dLab/dXYZ = [[0, 116 d_y, 0], [500 d_x, −500 d_y, 0], [0, 200 d_y, −200 d_z]].
    """
    fx, dx = _f_lab(X[0] * inv_white[0])
    fy, dy = _f_lab(X[1] * inv_white[1])
    fz, dz = _f_lab(X[2] * inv_white[2])
    return (
        (116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)),
        (dx * inv_white[0], dy * inv_white[1], dz * inv_white[2]),
    )


def _literal_metric(metric):
    """The metric code (0 | 1) a numba type fixes when a kernel is compiled, or None for a plain int.

    The nearest kernel is compiled for a literal metric (fallback/nearest/compiled.py), so that
    :func:`_residual` and :func:`_metric_jacobian` type only that metric's code: a ΔE*ab kernel
    never compiles the ΔE00 residual (a quarter of its compile time). A plain int types both, chosen
    per pixel (the brute-force reference, tests).
    """
    return metric.literal_value if isinstance(metric, types.IntegerLiteral) else None


@nb.njit(cache=True, inline="always", error_model="numpy")
def _residual_CIE1976(Lab, Lab_des):
    return (Lab[0] - Lab_des[0], Lab[1] - Lab_des[1], Lab[2] - Lab_des[2])


def _residual(Lab, Lab_des, metric):
    """The residual r (3-tuple, r·r = ΔE²) of Lab against Lab_des for metric 0 (CIE 1976) or 1 (CIE 2000)."""
    if metric == 0:
        return _residual_CIE1976(Lab, Lab_des)
    return residual_CIE2000(Lab_des, Lab)


@overload(_residual, inline="always", jit_options={"error_model": "numpy"})
def _residual_typed(Lab, Lab_des, metric):
    code = _literal_metric(metric)
    if code == 0:
        return lambda Lab, Lab_des, metric: _residual_CIE1976(Lab, Lab_des)
    if code == 1:
        return lambda Lab, Lab_des, metric: residual_CIE2000(Lab_des, Lab)
    return _residual


@nb.njit(cache=True, inline="always", error_model="numpy")
def objective(F, pixel):
    """E² of eq. 14 for LUT-space XYZ ``F`` (3-tuple) at one pixel."""
    g, ambient, Lab_des, inv_white, metric = pixel
    Lab, _ = lab_jacobian((g * F[0] + ambient[0], g * F[1] + ambient[1], g * F[2] + ambient[2]), inv_white)
    r = _residual(Lab, Lab_des, metric)
    return r[0] * r[0] + r[1] * r[1] + r[2] * r[2]


@nb.njit(cache=True, inline="always", error_model="numpy")
def objective_above(F, pixel, bound):
    """E² of ``objective``, or for CIE 1976 ΔL*² alone where that reaches ``bound`` (a lower bound:
    one cube root instead of three for a candidate that cannot win). Bitwise ``objective`` otherwise."""
    g, ambient, Lab_des, inv_white, metric = pixel
    if metric != 0:
        return objective(F, pixel)
    fy, _ = _f_lab((g * F[1] + ambient[1]) * inv_white[1])
    r0 = 116.0 * fy - 16.0 - Lab_des[0]
    if r0 * r0 >= bound:
        return r0 * r0
    fx, _ = _f_lab((g * F[0] + ambient[0]) * inv_white[0])
    fz, _ = _f_lab((g * F[2] + ambient[2]) * inv_white[2])
    r1, r2 = 500.0 * (fx - fy) - Lab_des[1], 200.0 * (fy - fz) - Lab_des[2]
    return r0 * r0 + r1 * r1 + r2 * r2


@nb.njit(cache=True, inline="always", error_model="numpy")
def apply(M, c):
    """M c for M given as three rows."""
    return (
        M[0][0] * c[0] + M[0][1] * c[1] + M[0][2] * c[2],
        M[1][0] * c[0] + M[1][1] * c[1] + M[1][2] * c[2],
        M[2][0] * c[0] + M[2][1] * c[1] + M[2][2] * c[2],
    )


@nb.njit(cache=True, inline="always", error_model="numpy")
def _jacobian_CIE2000(D, Lab, Lab_des, r):
    """G·D, G = dr/dLab by forward differences (FD_STEP) of the CIE 2000 residual r at Lab; D and the result as rows."""
    e0 = residual_CIE2000(Lab_des, (Lab[0] + FD_STEP, Lab[1], Lab[2]))
    e1 = residual_CIE2000(Lab_des, (Lab[0], Lab[1] + FD_STEP, Lab[2]))
    e2 = residual_CIE2000(Lab_des, (Lab[0], Lab[1], Lab[2] + FD_STEP))
    G = (
        ((e0[0] - r[0]) / FD_STEP, (e1[0] - r[0]) / FD_STEP, (e2[0] - r[0]) / FD_STEP),
        ((e0[1] - r[1]) / FD_STEP, (e1[1] - r[1]) / FD_STEP, (e2[1] - r[1]) / FD_STEP),
        ((e0[2] - r[2]) / FD_STEP, (e1[2] - r[2]) / FD_STEP, (e2[2] - r[2]) / FD_STEP),
    )
    c0 = apply(G, (D[0][0], D[1][0], D[2][0]))  # columns of G·D
    c1 = apply(G, (D[0][1], D[1][1], D[2][1]))
    c2 = apply(G, (D[0][2], D[1][2], D[2][2]))
    return ((c0[0], c1[0], c2[0]), (c0[1], c1[1], c2[1]), (c0[2], c1[2], c2[2]))


def _metric_jacobian(D, Lab, Lab_des, r, metric):
    """M = dr/dF (rows) from D = dLab/dF: D itself for CIE 1976 (G = I), G·D for CIE 2000."""
    if metric == 0:
        return D
    return _jacobian_CIE2000(D, Lab, Lab_des, r)


@overload(_metric_jacobian, inline="always", jit_options={"error_model": "numpy"})
def _metric_jacobian_typed(D, Lab, Lab_des, r, metric):
    code = _literal_metric(metric)
    if code == 0:
        return lambda D, Lab, Lab_des, r, metric: D
    if code == 1:
        return lambda D, Lab, Lab_des, r, metric: _jacobian_CIE2000(D, Lab, Lab_des, r)
    return _metric_jacobian


@nb.njit(cache=True, inline="always", error_model="numpy")
def evaluate(F, pixel):
    """E², r and the rows of M = dr/dF = G · dLab/dXYZ · g at LUT-space XYZ ``F`` (3-tuple) of one pixel.

    G = dr/dLab is the identity for CIE 1976 and forward differences
    (FD_STEP) of the CIE 2000 residual.
    """
    g, ambient, Lab_des, inv_white, metric = pixel
    Lab, d = lab_jacobian((g * F[0] + ambient[0], g * F[1] + ambient[1], g * F[2] + ambient[2]), inv_white)
    r = _residual(Lab, Lab_des, metric)
    D = (
        (0.0, 116.0 * g * d[1], 0.0),
        (500.0 * g * d[0], -500.0 * g * d[1], 0.0),
        (0.0, 200.0 * g * d[1], -200.0 * g * d[2]),
    )
    M = _metric_jacobian(D, Lab, Lab_des, r, metric)
    return r[0] * r[0] + r[1] * r[1] + r[2] * r[2], r, M


@nb.njit(cache=True, error_model="numpy")
def reference_Lab(T, k, inv_white):
    """Candidate-space point (3-tuple) of a LUT-space target T: Lab of k·T against XYZ_n (one compiled
    copy for the kernel's three call sites: inlined, they lengthened its first compilation)."""
    Lab, _ = lab_jacobian((k * T[0], k * T[1], k * T[2]), inv_white)
    return Lab


@nb.njit(cache=True, inline="always", error_model="numpy")
def pixel_row(i, g, ambient, Lab_des, inv_white, metric):
    """The ``pixel`` tuple of row i, and whether its data are usable (finite, g > 0)."""
    amb = (ambient[i, 0], ambient[i, 1], ambient[i, 2])
    des = (Lab_des[i, 0], Lab_des[i, 1], Lab_des[i, 2])
    ok = (
        np.isfinite(g[i])
        and g[i] > 0.0
        and np.isfinite(amb[0] + amb[1] + amb[2])
        and np.isfinite(des[0] + des[1] + des[2])
    )
    return (g[i], amb, des, inv_white, metric), ok


@nb.njit(cache=True, inline="always", error_model="numpy")
def clip(u, d, s, box):
    """The projection of u + s·d (3-tuples) onto the node box (2, 3)."""
    return (
        min(max(u[0] + s * d[0], box[0, 0]), box[1, 0]),
        min(max(u[1] + s * d[1], box[0, 1]), box[1, 1]),
        min(max(u[2] + s * d[2], box[0, 2]), box[1, 2]),
    )
