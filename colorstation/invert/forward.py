"""Forward tetrahedral interpolation on the rectilinear node grid of a TetraLUT.

colour-science's ``table_interpolation_tetrahedral`` assumes a uniform grid
over [0, 1]³, so this is our own: per axis the cell is found among the
(non-uniform) nodes and the fractional coordinate t = (c − n_i)/(n_{i+1} − n_i)
taken; the tetrahedron is chosen by the ordering of t (the same conditions,
in the same order, as colour's ``np.select``), and the value is

    (1 − t_a0) V_000 + (t_a0 − t_a1) V_1 + (t_a1 − t_a2) V_2 + t_a2 V_111,

i.e. eq. 7 read backwards with α = t_a0 − t_a1, β = t_a1 − t_a2, γ = t_a2.
On a uniform grid it equals colour's function (tested).
"""

from __future__ import annotations

import numpy as np

from colorstation.errors import InversionError
from colorstation.invert.tetra import KIND_AXES, TetraLUT


def tetra_of(tlut: TetraLUT, coords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tetrahedron holding each point and its barycentrics (eq. 7 weights of I_1…I_3).

    Parameters
    ----------
    tlut : TetraLUT
    coords : (n, 3) float, finite
        Node coordinates, clipped to the node range.

    Returns
    -------
    tetra : (n,) int64
    abc : (n, 3) float64
        α, β, γ.
    """
    shape = [a.size for a in tlut.nodes]
    cell, t = [], []
    for a, nodes in enumerate(tlut.nodes):
        c = np.clip(coords[:, a], nodes[0], nodes[-1])
        i = np.clip(np.searchsorted(nodes, c, side="right") - 1, 0, nodes.size - 2)
        cell.append(i)
        t.append((c - nodes[i]) / (nodes[i + 1] - nodes[i]))
    x, y, z = t
    kind = np.select(
        [
            (x > y) & (y > z),
            (x > z) & (z >= y),
            (z >= x) & (x > y),
            (y >= x) & (x > z),
            (y >= z) & (z >= x),
            (z > y) & (y >= x),
        ],
        [0, 1, 2, 3, 4, 5],
    )
    tetra = ((cell[0] * (shape[1] - 1) + cell[1]) * (shape[2] - 1) + cell[2]) * 6 + kind
    axes = KIND_AXES[kind]  # (n, 3)
    ts = np.take_along_axis(np.stack(t, axis=1), axes, axis=1)  # t_a0 ≥ t_a1 ≥ t_a2
    abc = np.stack([ts[:, 0] - ts[:, 1], ts[:, 1] - ts[:, 2], ts[:, 2]], axis=1)
    return tetra, abc


def forward(tlut: TetraLUT, coords) -> np.ndarray:
    """Tetrahedral interpolation of the LUT at node coordinates.

    Parameters
    ----------
    tlut : TetraLUT
    coords : (..., 3) float
        Node coordinates (drive values); clipped to the node range like
        colour-science does. NaN rows give NaN.

    Returns
    -------
    (..., 3) float64
        XYZ in the unit of the LUT.
    """
    coords = np.asarray(coords, dtype=np.float64)
    if coords.shape[-1:] != (3,):
        raise InversionError(f"coordinates have shape {coords.shape}", key="coords", expected="(..., 3)")
    flat = coords.reshape(-1, 3)
    bad = ~np.all(np.isfinite(flat), axis=1)
    tetra, abc = tetra_of(tlut, np.where(bad[:, None], 0.0, flat))
    V = tlut.vertex_XYZ[tetra]  # (n, 4, 3)
    out = V[:, 0] + np.einsum("nij,nj->ni", np.swapaxes(V[:, 1:] - V[:, :1], 1, 2), abc)  # eq. 7 inverted
    out[bad] = np.nan
    return out.reshape(coords.shape)
