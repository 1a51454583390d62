"""Numba backend: parallel inversion over pixels through the bin index.

Pixels are cut into blocks of ``BLOCK`` consecutive targets, the blocks run
in parallel (``prange``), and inside a block each target first tries the
tetrahedron that held the previous target: in an image neighbouring pixels
mostly fall in the same tetrahedron, or in one a few faces away, so the
search walks from it across the face whose barycentric is most negative,
for at most ``WALK`` tetrahedra. A tetrahedron met on the way is accepted
only when that is exact under the selection rule of
``colorstation.invert.invert``: it is ``exclusive`` (no other interior
overlaps it) and the target is strictly inside (min barycentric >
TOL.shortcut). Otherwise the target's bin is scanned in increasing
tetrahedron order, keeping the largest min barycentric and stopping early
at an exclusive, strictly containing one.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from colorstation.invert.tetra import WALK, TetraLUT
from colorstation.invert.tolerances import TOL

BLOCK = 2048
"""Targets per parallel work unit; long enough for the previous-tetrahedron guess to pay."""


def _ro(dtype, ndim):
    return nb.types.Array(dtype, ndim, "C", readonly=True)


_F1, _F2 = _ro(nb.float64, 1), _ro(nb.float64, 2)
_I1, _I2 = _ro(nb.int32, 1), _ro(nb.int32, 2)

# one explicit signature (writable arrays convert to read-only ones), so the
# cache holds a single compiled kernel whatever the callers' array flags
_SIGNATURE = nb.void(
    _F2,  # targets
    _F2,  # packed
    _ro(nb.boolean, 1),  # exclusive
    _F2,  # P
    _F1,  # origin
    _F1,  # lo
    _F1,  # fine_scale
    _I2,  # fine_to_bin
    _ro(nb.int64, 1),  # shape
    _I1,  # start
    _I1,  # tetra
    _I2,  # neighbours
    _F2,  # bounds
    nb.float64,  # eps
    nb.float64,  # shortcut
    nb.int64,  # block
    nb.float64[:, ::1],  # coords (out)
    nb.int32[::1],  # found_tetra (out)
)


@nb.njit(cache=True, inline="always", fastmath={"contract"})
def _min_bary(packed, t, y0, y1, y2):
    """min(α, β, γ, 1 − α − β − γ) of target y in tetrahedron t (eq. 7) and α, β, γ."""
    d0, d1, d2 = y0 - packed[t, 0], y1 - packed[t, 1], y2 - packed[t, 2]
    a = packed[t, 3] * d0 + packed[t, 4] * d1 + packed[t, 5] * d2
    b = packed[t, 6] * d0 + packed[t, 7] * d1 + packed[t, 8] * d2
    g = packed[t, 9] * d0 + packed[t, 10] * d1 + packed[t, 11] * d2
    # the paper's test α, β, γ ∈ [0, 1] also passes points beyond the face opposite
    # I_0; inside the tetrahedron needs the fourth barycentric 1 − α − β − γ ≥ 0
    return min(min(a, b), min(g, 1.0 - a - b - g)), a, b, g


@nb.njit(cache=True, inline="always", fastmath={"contract"})
def scan_bin(index, eps, shortcut, y0, y1, y2):
    """The tetrahedron of target y (finite) from its bin: (index or −1, α, β, γ).

    ``index`` is :func:`kernel_index`'s tuple without the node bounds.
    The bin's candidates in increasing tetrahedron order, keeping the largest
    min barycentric (ties to the lower index) and stopping at an exclusive one
    holding y strictly; −1 where the best is below −eps or y is outside the index.
    """
    packed, exclusive, P, origin, lo, fine_scale, fine_to_bin, shape, start, tetra = index
    n_fine = fine_to_bin.shape[1]
    best, a, b, g = -1, 0.0, 0.0, 0.0
    z0, z1, z2 = y0 - origin[0], y1 - origin[1], y2 - origin[2]
    f0 = ((P[0, 0] * z0 + P[0, 1] * z1 + P[0, 2] * z2) - lo[0]) * fine_scale[0]
    f1 = ((P[1, 0] * z0 + P[1, 1] * z1 + P[1, 2] * z2) - lo[1]) * fine_scale[1]
    f2 = ((P[2, 0] * z0 + P[2, 1] * z1 + P[2, 2] * z2) - lo[2]) * fine_scale[2]
    if not (f0 >= 0 and f0 < n_fine and f1 >= 0 and f1 < n_fine and f2 >= 0 and f2 < n_fine):
        return best, a, b, g
    bin_ = (fine_to_bin[0, int(f0)] * shape[1] + fine_to_bin[1, int(f1)]) * shape[2] + fine_to_bin[2, int(f2)]
    best_m = -np.inf
    for e in range(start[bin_], start[bin_ + 1]):
        t = tetra[e]
        m, ta, tb, tg = _min_bary(packed, t, y0, y1, y2)
        if m > best_m:  # strict: ties keep the lower index
            best_m, best, a, b, g = m, t, ta, tb, tg
            if m > shortcut and exclusive[t]:
                break
    if best_m < -eps:
        best = -1
    return best, a, b, g


@nb.njit(cache=True, inline="always", fastmath={"contract"})
def tetra_coords(packed, bounds, t, a, b, g):
    """eq. 9: I = M_RGB (α, β, γ)ᵀ + I_0 of tetrahedron t, clipped to the node bounds (2, 3): a 3-tuple."""
    c0 = packed[t, 12] + packed[t, 15] * a + packed[t, 16] * b + packed[t, 17] * g
    c1 = packed[t, 13] + packed[t, 18] * a + packed[t, 19] * b + packed[t, 20] * g
    c2 = packed[t, 14] + packed[t, 21] * a + packed[t, 22] * b + packed[t, 23] * g
    return (
        min(max(c0, bounds[0, 0]), bounds[1, 0]),
        min(max(c1, bounds[0, 1]), bounds[1, 1]),
        min(max(c2, bounds[0, 2]), bounds[1, 2]),
    )


@nb.njit(cache=True, inline="always", fastmath={"contract"})
def locate(y0, y1, y2, prev, index, neighbours, eps, shortcut):
    """The tetrahedron holding target y under the selection rule: (index or −1, α, β, γ).

    Walks up to ``WALK`` tetrahedra across ``neighbours`` (n_tet, 4) from ``prev``
    (the previous target's; −1: none), accepting only an exclusive one that
    holds y strictly — so the result does not depend on ``prev`` — then scans
    y's bin (:func:`scan_bin`, ``index`` its tuple). NaN or infinite y: −1.
    """
    packed, exclusive = index[0], index[1]
    best = -1
    a = b = g = 0.0
    finite = abs(y0) < np.inf and abs(y1) < np.inf and abs(y2) < np.inf  # False for NaN too
    t = prev if finite else -1
    for _ in range(WALK if t >= 0 else 0):
        m, a, b, g = _min_bary(packed, t, y0, y1, y2)
        if m > shortcut:
            if exclusive[t]:
                best = t
            break
        d = 1.0 - a - b - g  # cross the face opposite the vertex of the
        k = 0 if d == m else (1 if a == m else (2 if b == m else 3))  # smallest barycentric
        t = neighbours[t, k]
        if t < 0:
            break
    if best < 0 and finite:
        best, a, b, g = scan_bin(index, eps, shortcut, y0, y1, y2)
    return best, a, b, g


def kernel_index(tlut: TetraLUT) -> tuple:
    """The arrays :func:`scan_bin` and :func:`tetra_coords` read, in their order, then the node bounds."""
    ix = tlut.index
    return (
        tlut.packed,
        tlut.exclusive,
        ix.P,
        ix.origin,
        ix.lo,
        ix.fine_scale,
        ix.fine_to_bin,
        ix.shape,
        ix.start,
        ix.tetra,
        tlut.node_bounds,
    )


@nb.njit(_SIGNATURE, parallel=True, cache=True, fastmath={"contract"})
def _invert_kernel(
    targets,
    packed,
    exclusive,
    P,
    origin,
    lo,
    fine_scale,
    fine_to_bin,
    shape,
    start,
    tetra,
    neighbours,
    bounds,
    eps,
    shortcut,
    block,
    coords,
    found_tetra,
):
    """Fill coords (n, 3) and found_tetra (n,) (−1: not found) for targets (n, 3)."""
    n = targets.shape[0]
    index = (packed, exclusive, P, origin, lo, fine_scale, fine_to_bin, shape, start, tetra)
    for ib in nb.prange((n + block - 1) // block):
        prev = -1
        for q in range(ib * block, min(n, (ib + 1) * block)):
            best, a, b, g = locate(targets[q, 0], targets[q, 1], targets[q, 2], prev, index, neighbours, eps, shortcut)
            found_tetra[q] = best
            if best < 0:
                coords[q, 0] = coords[q, 1] = coords[q, 2] = np.nan
                continue
            prev = best
            coords[q, 0], coords[q, 1], coords[q, 2] = tetra_coords(packed, bounds, best, a, b, g)


def invert_numba(tlut: TetraLUT, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Invert through the bin index in parallel, as :func:`~colorstation.invert.invert_with_tetra`: targets
    (n, 3) float64 XYZ, C-contiguous → coords (n, 3) float64 (NaN where not found) and the containing
    tetrahedron (n,) int32 (−1 where not found)."""
    n = targets.shape[0]
    coords = np.empty((n, 3), dtype=np.float64)
    found = np.empty(n, dtype=np.int32)
    index = kernel_index(tlut)
    _invert_kernel(
        targets, *index[:-1], tlut.neighbours, index[-1], TOL.inside_float64, TOL.shortcut, BLOCK, coords, found
    )
    return coords, found
