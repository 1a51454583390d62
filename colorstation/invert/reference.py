"""NumPy reference inversion: every target against every tetrahedron, no index.

Exact and plain on purpose (the honest slow backend the others are tested
against): for a chunk of targets, eq. 7 is evaluated for all tetrahedra at
once, the selection rule of ``colorstation.invert.invert`` is applied with
``argmax``, and eq. 9 gives the node coordinates.
"""

from __future__ import annotations

import numpy as np

from colorstation.invert.tetra import TetraLUT
from colorstation.invert.tolerances import TOL

CHUNK_ELEMENTS = 1 << 18
"""Targets × tetrahedra per chunk (~6 MB of float64 barycentrics)."""


def invert_numpy(tlut: TetraLUT, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Brute-force inversion against every tetrahedron, as :func:`~colorstation.invert.invert_with_tetra`:
    targets (n, 3) float64 XYZ → coords (n, 3) float64 (NaN where not found) and the chosen tetrahedron
    (n,) int32 (−1 where not found)."""
    n = targets.shape[0]
    coords = np.full((n, 3), np.nan)
    chosen = np.full(n, -1, dtype=np.int32)
    step = max(1, CHUNK_ELEMENTS // tlut.n_tetrahedra)
    with np.errstate(invalid="ignore"):  # NaN / inf targets give NaN barycentrics
        for s in range(0, n, step):
            coords[s : s + step], chosen[s : s + step] = _chunk(tlut, targets[s : s + step])
    return coords, chosen


def _chunk(tlut: TetraLUT, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Invert the targets y (k, 3) against all tetrahedra: (coords (k, 3), chosen (k,))."""
    X0, M_inv = tlut.vertex_XYZ[:, 0], tlut.M_XYZ_inv
    d = y[:, None, :] - X0[None]  # (k, n_tet, 3)
    abc = (
        d[:, :, 0, None] * M_inv[None, :, :, 0]
        + d[:, :, 1, None] * M_inv[None, :, :, 1]
        + d[:, :, 2, None] * M_inv[None, :, :, 2]
    )  # eq. 7, (k, n_tet, 3)
    # each of α, β, γ in [0, 1] (the paper's wording) is not enough: a point
    # beyond the face opposite I_0 passes it; the sum condition closes that face
    m = np.minimum(abc.min(axis=2), 1.0 - abc.sum(axis=2))
    m = np.where(~tlut.degenerate[None] & ~np.isnan(m), m, -np.inf)
    best = np.argmax(m, axis=1)  # first maximum: ties go to the lowest index
    k = np.arange(y.shape[0])
    ok = m[k, best] >= -TOL.inside_float64
    I = tlut.vertex_RGB[best, 0] + np.einsum("kij,kj->ki", tlut.M_RGB[best], abc[k, best])  # eq. 9
    lo, hi = tlut.node_bounds
    return np.where(ok[:, None], np.clip(I, lo, hi), np.nan), np.where(ok, best, -1)
