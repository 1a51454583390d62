"""Exhaustive numba scans of the nearest fallback: the brute-force reference of eq. 14 and
the candidate spread of the index (gamut_index). numpy references with the same
signatures: gamut_numpy.brute_force_numpy and gamut_numpy.spread_numpy.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from colorstation.fallback.nearest.kernels import objective_at
from colorstation.fallback.nearest.model import clip, objective, pixel_row

POLISH_FLOOR = 1e-7
"""Smallest pattern-search step of the brute force (node units)."""


@nb.njit(cache=True, error_model="numpy")
def _brute_force_pixel(i, grid_u, grid_XYZ, g, ambient, Lab_des, XYZ_n, metric, grid, XYZ, box, step, u_out, de_out):
    """Row i of ``brute_force_kernel``."""
    inv_white = (1.0 / XYZ_n[0], 1.0 / XYZ_n[1], 1.0 / XYZ_n[2])
    pixel, ok = pixel_row(i, g, ambient, Lab_des, inv_white, metric)
    if not ok:
        u_out[i, 0] = u_out[i, 1] = u_out[i, 2] = np.nan
        de_out[i] = np.nan
        return
    best, f_best = 0, np.inf
    for m in range(grid_u.shape[0]):
        f = objective((grid_XYZ[m, 0], grid_XYZ[m, 1], grid_XYZ[m, 2]), pixel)
        if f < f_best:
            best, f_best = m, f
    u = (grid_u[best, 0], grid_u[best, 1], grid_u[best, 2])
    h = step
    while h > POLISH_FLOOR:
        improved = False
        for d in range(27):
            if d == 13:
                continue  # (0, 0, 0)
            trial = clip(u, (d // 9 - 1.0, (d // 3) % 3 - 1.0, d % 3 - 1.0), h, box)
            f = objective_at(trial, pixel, grid, XYZ, f_best)
            if f < f_best:
                u, f_best, improved = trial, f, True
        if not improved:
            h *= 0.5
    u_out[i, 0], u_out[i, 1], u_out[i, 2] = u
    de_out[i] = np.sqrt(f_best)


@nb.njit(parallel=True, cache=True, error_model="numpy")
def brute_force_kernel(grid_u, grid_XYZ, g, ambient, Lab_des, XYZ_n, metric, grid, XYZ, box, step, u_out, de_out):
    """Reference of eq. 14: every sample of a grid filling the node box, then a pattern search.

    grid_u, grid_XYZ : (m, 3) samples and F of them; the other inputs as
    gamut_kernels.nearest_kernel. step : first pattern step (node units);
    the 26 neighbours at the step are polled in order, each improvement
    taken at once, and the step halves when none improves, down to POLISH_FLOOR.
    """
    for i in nb.prange(g.shape[0]):
        # int64: prange's index is uint64 where it runs in parallel, int64 elsewhere (two compiles)
        _brute_force_pixel(
            np.int64(i), grid_u, grid_XYZ, g, ambient, Lab_des, XYZ_n, metric, grid, XYZ, box, step, u_out, de_out
        )


@nb.njit(parallel=True, cache=True, error_model="numpy")
def spread_kernel(centres, points, sample_u, coarse, nearest, distance, slack, reach, out):
    """Candidates per voxel centre: its ``near`` nearest samples, then a farthest-point spread.

    centres : (V, 3) reference Lab of the voxel centres
    points, sample_u : (m, 3) reference Lab and node coordinates of the samples
    coarse : (c,) int64 indices of the coarse samples
    nearest, distance : (V, near) the nearest samples and their distances (cKDTree)
    slack, reach : a coarse sample is eligible within max(its nearest distance,
        (1 + slack) · distance[:, 0]) + reach of the centre
    out : (V, K) int32; columns ``near``… get, one by one, the eligible coarse
        sample farthest in node space from those chosen (the nearest one when none is left)
    """
    V, near = nearest.shape
    for v in nb.prange(V):
        d = np.empty(coarse.size)
        for j in range(coarse.size):
            p = points[coarse[j]]
            d[j] = np.sqrt((p[0] - centres[v, 0]) ** 2 + (p[1] - centres[v, 1]) ** 2 + (p[2] - centres[v, 2]) ** 2)
        limit = max(d.min(), (1.0 + slack) * distance[v, 0]) + reach
        spread = np.empty(coarse.size)
        for j in range(coarse.size):
            if d[j] > limit:
                spread[j] = -1.0
                continue
            s = np.inf
            for k in range(near):
                s = min(s, _gap(sample_u, nearest[v, k], coarse[j]))
            spread[j] = s
        for k in range(near):
            out[v, k] = nearest[v, k]
        for k in range(near, out.shape[1]):
            pick = np.argmax(spread)
            if not spread[pick] > 0.0:
                out[v, k] = nearest[v, 0]
                continue
            out[v, k] = coarse[pick]
            for j in range(coarse.size):
                if spread[j] >= 0.0:
                    spread[j] = min(spread[j], _gap(sample_u, coarse[pick], coarse[j]))


@nb.njit(cache=True, inline="always", error_model="numpy")
def _gap(sample_u, a, b):
    """Distance in node space between samples a and b."""
    return np.sqrt(
        (sample_u[a, 0] - sample_u[b, 0]) ** 2
        + (sample_u[a, 1] - sample_u[b, 1]) ** 2
        + (sample_u[a, 2] - sample_u[b, 2]) ** 2
    )
