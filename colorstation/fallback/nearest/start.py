"""The once-per-LUT start table of the nearest fallback: where Gauss-Newton starts for a pixel.

Without ambient light the optimum of eq. 14 depends on the reference Lab q
of the target alone (gamut_index: Lab(c·X) scales all distances alike), so
it can be solved once per voxel of the candidate grid. Per voxel the table
holds the optimum u_c for the target at the voxel centre q_c and its slope
du/dq; a pixel starts from u_c + du/dq (q − q_c) and its own g, ambient
light and metric move the optimum from there, a short way for Gauss-Newton
(gamut_kernels.nearest_kernel). The table is solved by the kernel itself,
with the candidates alone (NO_START), in the ΔE*ab signature the search
compiles: building it compiles nothing more. ΔE*ab only (``start_table``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from colorstation.fallback.nearest.index import _CODE, NO_INTERIOR, NearestIndex, cached_per_lut, nearest_index
from colorstation.vocabulary import DELTA_E

SLOPE_STEP = 0.25
"""Step (voxels) of the slope's central differences."""
JUMP = 0.25
"""Optima at q_c ± SLOPE_STEP farther apart than this (node units, ∞-norm) lie in two basins: no slope."""


@dataclass(frozen=True, eq=False)
class StartTable:
    """voxel_start : (R, R, R, 12) float32 on the voxels of NearestIndex: per voxel u_c (3,), the optimum
    of eq. 14 for the target at its centre without ambient light, and du/dq (3 × 3, row-major) there."""

    voxel_start: np.ndarray


NO_START = StartTable(np.full((1, 1, 1, 12), np.nan, dtype=np.float32))
"""No table (a grid of one voxel, not the index's): the kernel starts from the candidates alone."""
NO_START.voxel_start.setflags(write=False)


def build_start_table(index: NearestIndex) -> StartTable:
    """Solve eq. 14 (ΔE*ab) at every voxel centre q_c and at q_c ± SLOPE_STEP voxels per axis (7 R³
    pixels of g = k, no ambient, Lab_des = q: the reference Lab's own pixel) with the kernel; the slope
    by central differences, zero across a basin's edge (JUMP)."""
    from colorstation.colorimetry import Lab_to_XYZ
    from colorstation.fallback.nearest.compiled import call_kernel, kernel_arguments
    from colorstation.fallback.nearest.kernels import ITERATIONS

    R = index.voxel_candidates.shape[:3]
    axes = [index.voxel_lo[a] + (np.arange(R[a]) + 0.5) / index.voxel_scale[a] for a in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    h = SLOPE_STEP / index.voxel_scale
    q = (centres[None] + np.concatenate([np.zeros((1, 3)), np.diag(h), -np.diag(h)])[:, None]).reshape(-1, 3)
    n = len(q)
    out = (np.empty((n, 3)), np.empty((n, 3)), np.empty(n))
    pixels = (Lab_to_XYZ(q, index.XYZ_n) / index.k, np.full(n, index.k), np.zeros((n, 3)), q)
    call_kernel(kernel_arguments(*pixels, 0, index, NO_START, NO_INTERIOR, ITERATIONS, out), "CIE 1976")
    u = out[0].reshape(7, -1, 3)
    step = u[1:4] - u[4:7]  # (axis, voxel, u)
    slope = step / (2.0 * h[:, None, None])
    slope[np.abs(step).max(axis=-1) > JUMP] = 0.0
    table = np.concatenate([u[0], np.transpose(slope, (1, 2, 0)).reshape(-1, 9)], axis=-1)
    table = table.reshape(R + (12,)).astype(np.float32)
    table.setflags(write=False)
    return StartTable(table)


def start_table(tetra, XYZ_n, metric: str) -> StartTable:
    """The StartTable of ``tetra`` for white ``XYZ_n`` and ``metric`` (a DELTA_E name), built on first use
    and kept like the indices (``index.cached_per_lut``: with the LUT, and on disk). NO_START for
    CIE 2000, whose ΔE00 does not scale with the colours' luminance: its optimum without ambient light
    depends on g as well as on q, so one table per LUT cannot hold it."""
    if DELTA_E.validate(metric) != "CIE 1976":
        return NO_START
    index = nearest_index(tetra, XYZ_n)
    build = functools.partial(build_start_table, index)
    return cached_per_lut(tetra, XYZ_n, "start", build, StartTable, code=_CODE + (__name__,))
