"""The once-per-LUT candidate index of the nearest fallback (paper Sec. 4.3, extended).

The paper puts 256·256·6 interpolated boundary colours into one kd-tree in
the LUT's XYZ. Here the boundary (the six faces of the node box) is sampled
and mapped to a *reference Lab*: the Lab of k·F(u) against the scene white,
k putting the LUT white at L* = 100. A pixel's target T of eq. 15 maps to
the same space. Without ambient and above the cube-root threshold this
ranks boundary points exactly as the pixel's own Lab does (Lab(c·X) is
Lab(X) scaled by c^(1/3) about L* = −16, so distances scale uniformly);
ambient light and the linear segment near black distort the ranking, by a
few percent of the distance.

A voxel grid over the reference Lab therefore lists, per voxel, the
``near`` samples nearest its centre plus a spread of candidates: of the
coarse samples (the node grid of the faces) within (1 + ``slack``) times the
nearest distance plus the voxel's half-diagonal, those farthest apart in
node space (greedy farthest-point order). Close to the gamut the spread is
local; far from it, where a few percent of the distance decide between a
corner and a point along an edge, the candidates cover every basin. The
pixel scores all of them with its own ΔE (gamut_kernels.nearest_kernel).
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass

import numpy as np

from colorstation.cache.store import cached
from colorstation.errors import ColorstationError
from colorstation.fallback.nearest.lab import residual_CIE2000_numpy
from colorstation.fallback.nearest.model import LOOKUP
from colorstation.fallback.nearest.scan import spread_kernel
from colorstation.invert.forward import forward

_CODE = (
    __name__,
    "colorstation.fallback.nearest.lab",
    "colorstation.fallback.nearest.model",
    "colorstation.fallback.nearest.scan",
    "colorstation.fallback.nearest.kernels",
    "colorstation.fallback.nearest.lookup",
    "colorstation.invert.forward",
    "colorstation.colorimetry",
)
"""Modules whose source defines the indices (the disk cache's code version)."""
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_CACHE_LOCK = threading.Lock()
_BLOCK = 1 << 17
"""Voxel–sample pairs per block of the ΔE00 ranking (bounds its temporary arrays)."""


class _CandidateTable:
    """Base of the indices: their voxel_lo, voxel_scale, voxel_candidates, sample_u and sample_XYZ fields."""

    @property
    def candidates(self) -> tuple:
        """The candidate table as the kernels take it (lookup.best_candidate)."""
        return self.voxel_lo, self.voxel_scale, self.voxel_candidates, self.sample_u, self.sample_XYZ


@dataclass(frozen=True, eq=False)
class NearestIndex(_CandidateTable):
    """Once-per-LUT data of the nearest fallback.

    grid, XYZ, box : the LUT for the kernels (``kernel_grid``)
    XYZ_n : (3,) white of the reference Lab; k : its scale (XYZ_n[1] / Y of the LUT white)
    sample_u, sample_XYZ : (m, 3) boundary samples (node units) and their LUT XYZ
    voxel_lo, voxel_scale : (3,) grid origin in reference Lab and voxels per Lab unit
    voxel_candidates : (R, R, R, K) int32 sample indices per voxel
    """

    grid: tuple
    XYZ: np.ndarray
    box: np.ndarray
    XYZ_n: np.ndarray
    k: float
    sample_u: np.ndarray
    sample_XYZ: np.ndarray
    voxel_lo: np.ndarray
    voxel_scale: np.ndarray
    voxel_candidates: np.ndarray


def subdivided(nodes: np.ndarray, per_cell: int) -> np.ndarray:
    """Every node and ``per_cell − 1`` evenly spaced points inside each cell, (per_cell·(N−1) + 1,)."""
    nodes = np.asarray(nodes, dtype=np.float64)
    t = np.arange(per_cell) / per_cell
    return np.append((nodes[:-1, None] + np.diff(nodes)[:, None] * t).ravel(), nodes[-1])


def boundary_samples(nodes, per_cell: int) -> np.ndarray:
    """(m, 3) distinct node coordinates on the six faces of the node box, ``per_cell`` per cell and axis."""
    axes = [subdivided(a, per_cell) for a in nodes]
    faces = []
    for a in range(3):
        b, c = [x for x in range(3) if x != a]
        B, C = np.meshgrid(axes[b], axes[c], indexing="ij")
        for side in (axes[a][0], axes[a][-1]):
            face = np.empty((B.size, 3))
            face[:, a], face[:, b], face[:, c] = side, B.ravel(), C.ravel()
            faces.append(face)
    return np.unique(np.concatenate(faces), axis=0)


def kernel_grid(tetra) -> tuple[tuple, np.ndarray, np.ndarray]:
    """(grid, XYZ, box) of the kernels (gamut_model): grid = (nodes (3, N_max), inv_width
    (3, N_max − 1), counts (3,) int64, lookup (3, LOOKUP) int32, lookup_scale (3,)), XYZ the
    LUT flattened (N_r·N_g·N_b·3,), box (2, 3) the lowest and highest node per axis."""
    counts = np.array([a.size for a in tetra.nodes], dtype=np.int64)
    nodes = np.stack([np.pad(a, (0, counts.max() - a.size), mode="edge") for a in tetra.nodes])
    inv_width = np.stack([np.pad(1.0 / np.diff(a), (0, counts.max() - a.size), mode="edge") for a in tetra.nodes])
    box = np.array([[a[0] for a in tetra.nodes], [a[-1] for a in tetra.nodes]])
    lookup_scale = LOOKUP / (box[1] - box[0])
    edges = [box[0, a] + np.arange(LOOKUP) / lookup_scale[a] for a in range(3)]
    lookup = np.stack(
        [np.clip(np.searchsorted(n, e, side="right") - 1, 0, n.size - 2) for n, e in zip(tetra.nodes, edges)]
    ).astype(np.int32)
    grid = (nodes, inv_width, counts, lookup, lookup_scale)
    XYZ = np.ascontiguousarray(tetra.XYZ, dtype=np.float64).ravel()
    _readonly(*grid, XYZ, box)
    return grid, XYZ, box


def build_nearest_index(
    tetra,
    XYZ_n,
    samples_per_cell: int = 4,
    voxels: int = 32,
    candidates: int = 3,
    near: int = 1,
    slack: float = 0.05,
    margin: float = 0.25,
) -> NearestIndex:
    """Sample the gamut boundary and list candidates per voxel of reference Lab.

    Parameters
    ----------
    tetra : TetraLUT
    XYZ_n : (3,) reference white, cd/m²
    samples_per_cell : boundary samples per LUT cell and axis (the coarse ones are the nodes)
    voxels : voxels per axis of the candidate grid
    candidates : K, samples listed per voxel, of which ``near`` are the nearest
    slack : relative distance beyond the nearest within which the spread candidates lie
    margin : growth of the grid box beyond the samples' box, per side, relative
    """
    from scipy.spatial import cKDTree  # imported when built: the kernel's helper (compiled.py) needs only kernel_grid

    from colorstation.colorimetry import XYZ_to_Lab

    XYZ_n = np.asarray(XYZ_n, dtype=np.float64)
    grid, XYZ, box = kernel_grid(tetra)
    white_Y = forward(tetra, box[1][None])[0, 1]
    if not (white_Y > 0 and np.all(XYZ_n > 0)):
        raise ColorstationError(
            "the LUT white or the reference white has no positive luminance",
            key="XYZ_n",
            expected="positive XYZ_n and a LUT whose white has Y > 0",
        )
    k = float(XYZ_n[1] / white_Y)
    sample_u = boundary_samples(tetra.nodes, samples_per_cell)
    sample_XYZ = forward(tetra, sample_u)
    points = XYZ_to_Lab(k * sample_XYZ, XYZ_n)
    coarse = np.flatnonzero(np.all([np.isin(sample_u[:, a], tetra.nodes[a]) for a in range(3)], axis=0))
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = margin * (hi - lo)
    lo, hi = lo - pad, hi + pad
    scale = voxels / (hi - lo)
    centres = np.stack(
        np.meshgrid(*[lo[a] + (np.arange(voxels) + 0.5) / scale[a] for a in range(3)], indexing="ij"), axis=-1
    ).reshape(-1, 3)
    reach = 0.5 * float(np.linalg.norm(1.0 / scale))
    distance, nearest = cKDTree(points).query(centres, k=near)
    table = np.empty((len(centres), candidates), dtype=np.int32)
    spread_kernel(
        centres,
        points,
        sample_u,
        coarse,
        nearest.reshape(len(centres), near),
        distance.reshape(len(centres), near),
        slack,
        reach,
        table,
    )
    table = table.reshape(voxels, voxels, voxels, candidates)
    _readonly(XYZ_n, sample_u, sample_XYZ, lo, scale, table)
    return NearestIndex(grid, XYZ, box, XYZ_n, k, sample_u, sample_XYZ, lo, scale, table)


@dataclass(frozen=True, eq=False)
class InteriorIndex(_CandidateTable):
    """Candidates inside the node box, for ΔE00, whose optimum need not lie on the boundary.

    ΔE00 weighs chroma differences by the pair's mean chroma, so for a target
    far outside the gamut a low-chroma colour inside it can score best. The
    node grid, every ``every``-th node per axis and the last, is ranked per
    voxel centre by ΔE00 in the reference Lab.

    voxel_lo, voxel_scale : (3,) as NearestIndex, on a coarser grid
    voxel_candidates : (R, R, R, K) int32 indices into sample_u
    sample_u, sample_XYZ : (m, 3) grid points (node units) and their LUT XYZ
    """

    voxel_lo: np.ndarray
    voxel_scale: np.ndarray
    voxel_candidates: np.ndarray
    sample_u: np.ndarray
    sample_XYZ: np.ndarray


def _readonly(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    for x in arrays:
        x.setflags(write=False)
    return arrays


NO_INTERIOR = InteriorIndex(
    *_readonly(np.zeros(3), np.ones(3), np.zeros((1, 1, 1, 0), dtype=np.int32), np.zeros((1, 3)), np.zeros((1, 3)))
)
"""No candidates inside the box (K = 0): for ΔE*ab the optimum of an out-of-gamut target is on the
boundary. Read-only like a built index, so that the kernels see the same argument types."""


def build_interior_index(
    tetra, index: NearestIndex, voxels: int = 16, every: int = 2, candidates: int = 4
) -> InteriorIndex:
    """Rank the coarse node grid by ΔE00 at each voxel centre of the reference Lab (numpy, once)."""
    from colorstation.colorimetry import XYZ_to_Lab

    axes = [np.union1d(a[::every], a[-1:]) for a in tetra.nodes]
    sample_u = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    sample_XYZ = forward(tetra, sample_u)
    points = XYZ_to_Lab(index.k * sample_XYZ, index.XYZ_n)
    hi = index.voxel_lo + index.voxel_candidates.shape[0] / index.voxel_scale
    scale = voxels / (hi - index.voxel_lo)
    centres = np.stack(
        np.meshgrid(*[index.voxel_lo[a] + (np.arange(voxels) + 0.5) / scale[a] for a in range(3)], indexing="ij"),
        axis=-1,
    ).reshape(-1, 3)
    ranked = np.empty((len(centres), candidates), dtype=np.int32)
    block = max(1, _BLOCK // len(points))
    for s in range(0, len(centres), block):
        c = centres[s : s + block]
        r = residual_CIE2000_numpy(
            np.broadcast_to(c[:, None], (len(c), len(points), 3)),
            np.broadcast_to(points[None], (len(c), len(points), 3)),
        )
        score = np.einsum("vmi,vmi->vm", r, r)
        best = np.argpartition(score, candidates - 1, axis=1)[:, :candidates]
        order = np.argsort(np.take_along_axis(score, best, axis=1), axis=1)
        ranked[s : s + block] = np.take_along_axis(best, order, axis=1)
    return InteriorIndex(
        index.voxel_lo, *_readonly(scale, ranked.reshape(voxels, voxels, voxels, candidates), sample_u, sample_XYZ)
    )


def nearest_index(tetra, XYZ_n) -> NearestIndex:
    """The NearestIndex of ``tetra`` for white ``XYZ_n``, built on first use and kept with the LUT.

    Kept in a WeakKeyDictionary keyed by the TetraLUT, so it lives as long as the LUT does.
    """
    return cached_per_lut(tetra, XYZ_n, "boundary", lambda: build_nearest_index(tetra, XYZ_n), NearestIndex)


def interior_index(tetra, XYZ_n) -> InteriorIndex:
    """The InteriorIndex of ``tetra`` for white ``XYZ_n`` (built on first use of ΔE00, kept like nearest_index)."""
    index = nearest_index(tetra, XYZ_n)
    return cached_per_lut(tetra, XYZ_n, "interior", lambda: build_interior_index(tetra, index), InteriorIndex)


def cached_per_lut(tetra, XYZ_n, kind: str, build, cls, code: tuple = _CODE):
    """In memory per TetraLUT and white, and on disk (``colorstation.cache``) across runs."""
    XYZ_n = np.asarray(XYZ_n, dtype=np.float64)
    key = (kind,) + tuple(float(x) for x in XYZ_n)
    with _CACHE_LOCK:
        per_lut = _CACHE.setdefault(tetra, {})
        if key not in per_lut:
            inputs = {"nodes": tetra.nodes, "XYZ": tetra.XYZ, "XYZ_n": XYZ_n}
            per_lut[key] = cached(f"nearest-{kind}", inputs, build, cls=cls, code=code)
        return per_lut[key]
