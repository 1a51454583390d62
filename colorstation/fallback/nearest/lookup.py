"""The nearest kernel's look-ups in the voxel grid of the reference Lab (gamut_index): a pixel's
voxel, its candidates scored with the pixel's own E², and its start from the start table (start.py).

``candidates`` = (voxel_lo (3,), voxel_scale (3,), voxel_candidates (R, R, R, K) int32,
sample_u (m, 3), sample_XYZ (m, 3)): ``_CandidateTable.candidates`` of gamut_index.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from colorstation.fallback.nearest.model import clip, objective_above
from colorstation.fallback.nearest.prefetch import prefetch
from colorstation.invert.compile_options import NO_REFCOUNTS, REORDERED_ARITHMETIC


@nb.njit(cache=True, inline="always", error_model="numpy")
def _voxel(q, lo, scale, count):
    """Voxel index of coordinate q, clamped to [0, count − 1]; 0 for NaN."""
    x = (q - lo) * scale
    if not np.isfinite(x):
        return 0
    return int(min(max(x, 0.0), count - 1.0))


@nb.njit(cache=True, inline="always", error_model="numpy")
def voxel_of(q, candidates):
    """The voxel (3-tuple of indices) of candidate-space point q in a candidate table (``best_candidate``)."""
    lo, scale, table = candidates[0], candidates[1], candidates[2]
    R = table.shape
    return (
        _voxel(q[0], lo[0], scale[0], R[0]),
        _voxel(q[1], lo[1], scale[1], R[1]),
        _voxel(q[2], lo[2], scale[2], R[2]),
    )


@nb.njit(cache=True, inline="always", error_model="numpy")
def prefetch_samples(q, candidates):
    """Prefetch the samples listed in q's voxel (its table line was prefetched a pixel before)."""
    table, sample_XYZ = candidates[2], candidates[4]
    v0, v1, v2 = voxel_of(q, candidates)
    for j in range(table.shape[3]):
        prefetch(sample_XYZ, (table[v0, v1, v2, j], 0))


@nb.njit(cache=True, error_model="numpy", fastmath=REORDERED_ARITHMETIC, **NO_REFCOUNTS)
def best_candidate(q, pixel, candidates, best_u, f_best):
    """The lowest-E² sample listed in q's voxel if lower than f_best, else (best_u, f_best).

    candidates : (voxel_lo (3,), voxel_scale (3,), voxel_candidates (R, R, R, K) int32,
    sample_u (m, 3), sample_XYZ (m, 3)).
    """
    table, sample_u, sample_XYZ = candidates[2], candidates[3], candidates[4]
    v0, v1, v2 = voxel_of(q, candidates)
    for j in range(table.shape[3]):
        m = table[v0, v1, v2, j]
        f = objective_above((sample_XYZ[m, 0], sample_XYZ[m, 1], sample_XYZ[m, 2]), pixel, f_best)
        if f < f_best:
            best_u, f_best = (sample_u[m, 0], sample_u[m, 1], sample_u[m, 2]), f
    return best_u, f_best


@nb.njit(cache=True, inline="always", error_model="numpy")
def table_start(q, v, candidates, starts, box):
    """The start of voxel v (3-tuple) for candidate-space point q: u_c + du/dq (q − q_c) clipped to the node
    box, from the start table (R, R, R, 12) (start.StartTable); NaN in its first element for none."""
    lo, scale = candidates[0], candidates[1]
    if starts.shape[0] != candidates[2].shape[0]:
        return (np.nan, np.nan, np.nan)
    v0, v1, v2 = v
    d = (
        q[0] - lo[0] - (v0 + 0.5) / scale[0],
        q[1] - lo[1] - (v1 + 0.5) / scale[1],
        q[2] - lo[2] - (v2 + 0.5) / scale[2],
    )
    slope = (
        starts[v0, v1, v2, 3] * d[0] + starts[v0, v1, v2, 4] * d[1] + starts[v0, v1, v2, 5] * d[2],
        starts[v0, v1, v2, 6] * d[0] + starts[v0, v1, v2, 7] * d[1] + starts[v0, v1, v2, 8] * d[2],
        starts[v0, v1, v2, 9] * d[0] + starts[v0, v1, v2, 10] * d[1] + starts[v0, v1, v2, 11] * d[2],
    )
    u_c = (float(starts[v0, v1, v2, 0]), float(starts[v0, v1, v2, 1]), float(starts[v0, v1, v2, 2]))
    return clip(u_c, slope, 1.0, box)
