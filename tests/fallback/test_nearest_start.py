"""The nearest fallback's start table (fallback/nearest/start.py): its optima are eq. 14's, it is
kept per LUT and white (ΔE*ab alone), and it moves where Gauss-Newton starts, not where it ends."""

from __future__ import annotations

import numpy as np
import pytest

from colorstation.bench.nearest import D65_WHITE, random_pixels, synthetic_tetra
from colorstation.colorimetry import Lab_to_XYZ
from colorstation.fallback.dispatch import PixelContext
from colorstation.fallback.nearest import compiled, search
from colorstation.fallback.nearest.index import NO_INTERIOR, nearest_index
from colorstation.fallback.nearest.kernels import ITERATIONS
from colorstation.fallback.nearest.start import NO_START, start_table


@pytest.fixture(scope="module")
def tetra():
    return synthetic_tetra()


def _solve(tetra, targets, ctx, starts):
    """The kernel on these pixels with the start table ``starts`` (NO_START: the candidates alone)."""
    n = len(targets)
    index = nearest_index(tetra, ctx.XYZ_n)
    out = (np.empty((n, 3)), np.empty((n, 3)), np.empty(n))
    pixels = (np.asarray(ctx.g, float), np.ascontiguousarray(ctx.ambient), np.ascontiguousarray(ctx.desired_Lab))
    arguments = compiled.kernel_arguments(targets, *pixels, 0, index, starts, NO_INTERIOR, ITERATIONS, out)
    compiled.call_kernel(arguments, "CIE 1976")
    return out


def test_the_tables_optima_are_the_brute_force_optima_at_the_voxel_centres(tetra):
    index = nearest_index(tetra, D65_WHITE)
    table = start_table(tetra, D65_WHITE, "CIE 1976").voxel_start
    assert table.shape == index.voxel_candidates.shape[:3] + (12,) and table.dtype == np.float32
    assert np.all(np.isfinite(table))
    rng = np.random.default_rng(31)
    voxels = rng.integers(0, table.shape[0], (300, 3))
    q = index.voxel_lo + (voxels + 0.5) / index.voxel_scale
    ctx = PixelContext(np.full(300, index.k), np.zeros((300, 3)), q, D65_WHITE)
    _, de_ref = search.brute_force_nearest(tetra, ctx, samples_per_cell=4)
    u = table[tuple(voxels.T)][:, :3].astype(np.float64)
    _, _, de = _solve(tetra, Lab_to_XYZ(q, D65_WHITE) / index.k, ctx, NO_START)
    assert np.all((u >= index.box[0] - 1e-6) & (u <= index.box[1] + 1e-6))
    assert np.mean(de - de_ref <= 0.3) >= 0.99  # what the table holds is the optimum there


def test_the_table_moves_the_start_not_the_optimum(tetra):
    targets, ctx = random_pixels(tetra, 3000, seed=32)
    with_table = _solve(tetra, targets, ctx, start_table(tetra, D65_WHITE, "CIE 1976"))
    without = _solve(tetra, targets, ctx, NO_START)
    excess = with_table[2] - without[2]
    assert np.mean(np.abs(excess) <= 0.01) >= 0.99
    assert np.mean(excess <= 0.3) >= 0.998


def test_the_table_is_kept_per_lut_and_white_for_CIE1976_alone(tetra):
    first = start_table(tetra, D65_WHITE, "CIE 1976")
    assert start_table(tetra, D65_WHITE.copy(), "CIE 1976") is first
    assert start_table(tetra, D65_WHITE * 2, "CIE 1976") is not first
    assert start_table(tetra, D65_WHITE, "CIE 2000") is NO_START  # ΔE00 does not scale with luminance
