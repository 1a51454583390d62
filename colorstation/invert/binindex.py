"""Bin index: which tetrahedra a target in each box of the target space must test.

The paper's Algorithm 1 tests every subcube's bounding box against every
target. Instead, the target space is mapped by the colour-mixing matrix of
eq. 11–13 to approximately linear-light RGB,

    u = P · (XYZ − XYZ_black),   P = M⁻¹ (eq. 12, 13),

where a LUT cell is close to an axis-aligned box. That space is cut into a
rectilinear grid of bins whose edges follow the quantiles of the nodes' u
(so the small near-black cells of a gamma-shaped LUT get small bins), each
edge snapped to a uniform "fine" grid so that a target finds its bin with
one table look-up per axis. A bin lists (CSR: ``start``, ``tetra``) every
non-degenerate tetrahedron that can reach it: bounding boxes overlap and no
face plane of the tetrahedron, inflated by ``TOL.cull_margin`` barycentric
units, separates it from the bin box (grown by ``TOL.bin_slack``).

P only shapes the bins; any invertible P gives the same inversion result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colorstation.invert.tolerances import TOL

N_FINE = 4096
"""Fine cells per axis; bin edges sit on fine-cell edges (look-up table length)."""

MAX_COND = 1e8
"""Above this condition number of eq. 12's M the bins are cut in XYZ itself (P = 1/range)."""


@dataclass(frozen=True, eq=False)
class BinIndex:
    """Rectilinear bins of the target space with their candidate tetrahedra.

    A target y is in fine cell f_a = ⌊(u_a − lo_a) · fine_scale_a⌋ of axis a,
    u = P (y − origin); it lies outside the index (and the gamut) unless
    0 ≤ f_a < N_FINE on every axis. Its bin is
    ``(fine_to_bin[0, f_0] · shape[1] + fine_to_bin[1, f_1]) · shape[2] + fine_to_bin[2, f_2]``.

    Attributes
    ----------
    P : (3, 3) float64
        Target (XYZ) to bin-space matrix.
    origin : (3,) float64
        XYZ of the black node.
    lo, fine_scale : (3,) float64
        Lower edge of the index in u, and fine cells per unit of u.
    fine_to_bin : (3, N_FINE) int32
        Bin index along each axis of every fine cell.
    edges : (3,) tuple of (shape[a] + 1,) float64
        Bin edges in u.
    shape : (3,) int64
        Bins per axis.
    start : (n_bins + 1,) int32
        Candidates of bin b are ``tetra[start[b]:start[b+1]]``.
    tetra : (n_entries,) int32
        Tetrahedron indices, increasing within each bin.
    """

    P: np.ndarray
    origin: np.ndarray
    lo: np.ndarray
    fine_scale: np.ndarray
    fine_to_bin: np.ndarray
    edges: tuple[np.ndarray, np.ndarray, np.ndarray]
    shape: np.ndarray
    start: np.ndarray
    tetra: np.ndarray

    def locate(self, targets: np.ndarray) -> np.ndarray:
        """Bin of every target, (n,) int64; −1 outside the index or for NaN.

        Parameters
        ----------
        targets : (n, 3) float
            XYZ.
        """
        f = np.floor(((targets - self.origin) @ self.P.T - self.lo) * self.fine_scale)
        ok = np.all((f >= 0) & (f < N_FINE), axis=1)
        f = np.where(ok[:, None], f, 0).astype(np.int64)
        b = self.fine_to_bin[np.arange(3), f]
        flat = (b[:, 0] * self.shape[1] + b[:, 1]) * self.shape[2] + b[:, 2]
        return np.where(ok, flat, -1)

    def candidate_counts(self) -> np.ndarray:
        """(n_bins,) int: candidates per bin (for sizing reports)."""
        return np.diff(self.start)


def mixing_matrix_inverse(XYZ: np.ndarray) -> np.ndarray:
    """(3, 3) P of the bin space: M⁻¹ of eq. 12–13 from the LUT's corner nodes.

    Falls back to a per-axis scaling of XYZ when M is ill-conditioned (a
    LUT whose primaries are not independent); this changes bin shapes only.
    """
    black = XYZ[0, 0, 0]
    M = np.stack([XYZ[-1, 0, 0] - black, XYZ[0, -1, 0] - black, XYZ[0, 0, -1] - black], axis=1)
    if np.linalg.cond(M) < MAX_COND:
        return np.linalg.inv(M)
    span = np.ptp(XYZ.reshape(-1, 3), axis=0)
    return np.diag(1.0 / np.where(span > 0, span, 1.0))


def build_bin_index(
    XYZ: np.ndarray, vertex_XYZ: np.ndarray, M_inv: np.ndarray, degenerate: np.ndarray, bins_per_cell: float
) -> BinIndex:
    """Cut the bin space and list each bin's candidate tetrahedra.

    Parameters
    ----------
    XYZ : (N_r, N_g, N_b, 3) float64
        The LUT.
    vertex_XYZ : (n_tet, 4, 3) float64
        Tetrahedron vertices.
    M_inv : (n_tet, 3, 3) float64
        Inverse of eq. 8 per tetrahedron.
    degenerate : (n_tet,) bool
        Tetrahedra left out of every bin.
    bins_per_cell : float
        Bins per axis = round(bins_per_cell · (max N_a − 1)). Every Kirk
        tetrahedron holds its cell's diagonal, so a bin near a node meets ~24;
        3 per cell gives ~7 candidates per bin on the 12³ synthetic LUT (2: ~11).
    """
    P = mixing_matrix_inverse(XYZ)
    origin = XYZ[0, 0, 0].copy()
    u_nodes = (XYZ.reshape(-1, 3) - origin) @ P.T
    lo, hi = u_nodes.min(axis=0), u_nodes.max(axis=0)
    pad = 1e-3 * np.maximum(hi - lo, 1e-300)  # targets up to the inside ε outside a face
    lo, hi = lo - pad, hi + pad
    fine_scale = N_FINE / (hi - lo)
    n_bins = max(1, int(round(bins_per_cell * (max(XYZ.shape[:3]) - 1))))
    edges, fine_to_bin = [], np.empty((3, N_FINE), dtype=np.int32)
    for a in range(3):
        q = np.quantile(u_nodes[:, a], np.linspace(0.0, 1.0, n_bins + 1))
        cut = np.clip(np.round((q - lo[a]) * fine_scale[a]), 0, N_FINE).astype(np.int64)
        cut = np.unique(np.concatenate([[0], cut, [N_FINE]]))
        fine_to_bin[a] = np.searchsorted(cut, np.arange(N_FINE), side="right") - 1
        edges.append(lo[a] + cut / fine_scale[a])
    shape = np.array([e.size - 1 for e in edges], dtype=np.int64)
    tet, flat = _candidates(vertex_XYZ, M_inv, degenerate, P, origin, lo, fine_scale, fine_to_bin, edges, shape)
    order = np.lexsort((tet, flat))
    start = np.zeros(int(np.prod(shape)) + 1, dtype=np.int64)
    np.cumsum(np.bincount(flat, minlength=start.size - 1), out=start[1:])
    arrays = [P, origin, lo, fine_scale, fine_to_bin, shape, start.astype(np.int32), tet[order].astype(np.int32)]
    for x in arrays:
        x.setflags(write=False)
    for e in edges:
        e.setflags(write=False)
    return BinIndex(
        P=arrays[0],
        origin=arrays[1],
        lo=arrays[2],
        fine_scale=arrays[3],
        fine_to_bin=arrays[4],
        edges=tuple(edges),
        shape=arrays[5],
        start=arrays[6],
        tetra=arrays[7],
    )


TETRA_EDGES = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
TETRA_FACES = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
BOX_CORNERS = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=np.float64)


def tetra_axes(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Face normals (k, 4, 3) and edge vectors (k, 6, 3) of tetrahedra V (k, 4, 3)."""
    e = V[:, TETRA_EDGES[:, 1]] - V[:, TETRA_EDGES[:, 0]]
    f = V[:, TETRA_FACES]
    normals = np.cross(f[:, :, 1] - f[:, :, 0], f[:, :, 2] - f[:, :, 0])
    return normals, e


def separating_gap(A: np.ndarray, B: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Largest gap between the projections of convex hulls A and B over candidate axes.

    Separating-axis theorem: two convex polytopes have disjoint interiors iff
    the projections on one of their face normals or edge-edge cross products
    are disjoint. Axes of (near) zero length are ignored.

    Parameters
    ----------
    A : (k, n_a, 3), B : (k, n_b, 3) float
        Vertices.
    axes : (k, m, 3) float
        Candidate axes (any length; normalised here).

    Returns
    -------
    (k,) float
        max over axes of the gap between the intervals (positive: separated by
        that distance; negative: the overlap along the best axis).
    """
    norm = np.linalg.norm(axes, axis=2, keepdims=True)
    usable = norm[..., 0] > 1e-12 * norm.max(axis=1)
    n = axes / np.where(norm > 0, norm, 1.0)
    nt = np.swapaxes(n, 1, 2)
    pa, pb = A @ nt, B @ nt  # (k, n_a | n_b, m)
    gap = np.maximum(pb.min(axis=1) - pa.max(axis=1), pa.min(axis=1) - pb.max(axis=1))
    return np.where(usable, gap, -np.inf).max(axis=1)


def _candidates(vertex_XYZ, M_inv, degenerate, P, origin, lo, fine_scale, fine_to_bin, edges, shape, chunk=1 << 15):
    """(tetra (k,), bin (k,)) pairs whose boxes intersect the ε-inflated tetrahedron.

    The tetrahedron is scaled about its centroid by s = 1 + 4 · TOL.cull_margin,
    which contains every point with barycentrics ≥ −TOL.cull_margin; the bin
    box is grown by TOL.bin_slack. The test is the exact separating-axis test:
    the 3 box axes (bounding boxes) and the 4 face normals first, as they
    are cheap, then the 18 edge × box-axis products on what survives. Each
    bin thus lists exactly the tetrahedra that can accept one of its targets.
    """
    live = np.flatnonzero(~degenerate)
    u = (vertex_XYZ[live] - origin) @ P.T  # (m, 4, 3)
    centroid = u.mean(axis=1, keepdims=True)
    u = centroid + (1.0 + 4.0 * TOL.cull_margin) * (u - centroid)
    u_lo, u_hi = u.min(axis=1), u.max(axis=1)
    # bin range from the fine cells one beyond the box (a fine cell exceeds the bin slack)
    f_lo = np.clip(np.floor((u_lo - lo) * fine_scale).astype(np.int64) - 1, 0, N_FINE - 1)
    f_hi = np.clip(np.floor((u_hi - lo) * fine_scale).astype(np.int64) + 1, 0, N_FINE - 1)
    b0 = np.stack([fine_to_bin[a, f_lo[:, a]] for a in range(3)], axis=1).astype(np.int64)
    b1 = np.stack([fine_to_bin[a, f_hi[:, a]] for a in range(3)], axis=1).astype(np.int64)
    span = b1 - b0 + 1
    count = np.prod(span, axis=1)
    owner = np.repeat(np.arange(live.size), count)
    k = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    sp = span[owner]
    ijk = b0[owner] + np.stack([k // (sp[:, 1] * sp[:, 2]), (k // sp[:, 2]) % sp[:, 1], k % sp[:, 2]], axis=1)
    lo_box = np.stack([edges[a][ijk[:, a]] for a in range(3)], axis=1)
    hi_box = np.stack([edges[a][ijk[:, a] + 1] for a in range(3)], axis=1)
    centre, half = 0.5 * (lo_box + hi_box), 0.5 * (hi_box - lo_box) * (1.0 + 2.0 * TOL.bin_slack)
    keep = np.all((centre - half <= u_hi[owner]) & (centre + half >= u_lo[owner]), axis=1)  # box axes
    # face normals: barycentrics are affine in u, λ = A u + c, A = M⁻¹ P⁻¹ (eq. 7);
    # the box is outside face i when max over the box of λ_i < −cull_margin
    A = M_inv[live] @ np.linalg.inv(P)
    c = (M_inv[live] @ (origin - vertex_XYZ[live, 0])[:, :, None])[..., 0]
    A4 = np.concatenate([A, -A.sum(axis=1, keepdims=True)], axis=1)  # δ = 1 − α − β − γ
    c4 = np.concatenate([c, 1.0 - c.sum(axis=1, keepdims=True)], axis=1)
    idx = np.flatnonzero(keep)
    o = owner[idx]
    box_max = (A4[o] @ centre[idx, :, None])[..., 0] + c4[o] + (np.abs(A4[o]) @ half[idx, :, None])[..., 0]
    idx = idx[np.all(box_max >= -TOL.cull_margin, axis=1)]
    _, tet_edges = tetra_axes(u)
    box_axes = np.eye(3)
    keep = np.zeros(owner.size, dtype=bool)
    for s in range(0, idx.size, chunk):
        j = idx[s : s + chunk]
        o = owner[j]
        corners = centre[j, None] + BOX_CORNERS[None] * half[j, None]
        cross = np.cross(tet_edges[o][:, :, None, :], box_axes[None, None]).reshape(-1, 18, 3)
        keep[j] = separating_gap(u[o], corners, cross) <= 0.0
    flat = (ijk[:, 0] * shape[1] + ijk[:, 1]) * shape[2] + ijk[:, 2]
    return live[owner[keep]], flat[keep]
