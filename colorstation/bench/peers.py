"""Peer inversions the benchmark compares ours against.

- ``Algorithm1``: the paper's Algorithm 1 (section 4.2) as written, in
  vectorised numpy: a loop over subcubes with the bounding-box cull, the six
  tetrahedra of each, M_XYZ built and inverted in the loop, the barycentric
  test "α, β, γ ∈ [0, 1]" exactly as the paper states it (without the sum
  condition), later tetrahedra overwriting earlier ones.
- ``ScipyDelaunay``: scipy ``LinearNDInterpolator`` over the LUT nodes, a
  Delaunay triangulation of the XYZ nodes mapped to their coordinates.
- ``ColourLUT3DInvert``: colour-science ``LUT3D.invert`` (a KD-tree on the
  forward table, Shepard-weighted, smoothed; see the reference notes) then
  ``LUT3D.apply`` of the inverse (trilinear). It needs a uniform domain
  [0, 1]³ for input and output, so the forward LUT is resampled to uniform
  nodes with our ``forward`` and XYZ is divided by the largest node value.

Each has ``build()`` (timed apart) and ``query(targets (n, 3)) -> coords
(n, 3)`` (NaN where the peer returns nothing).
"""

from __future__ import annotations

import numpy as np

from colorstation.invert import TetraLUT, forward
from colorstation.invert.tetra import KIND_VERTEX_OFFSETS


class Algorithm1:
    """The paper's Algorithm 1 on the LUT grid (rectilinear nodes allowed)."""

    name = "algorithm1"

    def __init__(self, tlut: TetraLUT):
        self.nodes, self.XYZ = tlut.nodes, tlut.XYZ

    def build(self) -> None:
        """The bounding box of each subcube "is computed in advance"."""
        X = self.XYZ
        corners = np.stack(
            [
                X[i : X.shape[0] - 1 + i, j : X.shape[1] - 1 + j, k : X.shape[2] - 1 + k]
                for i in (0, 1)
                for j in (0, 1)
                for k in (0, 1)
            ],
            axis=3,
        )  # (.., 8, 3)
        self.box_lo, self.box_hi = corners.min(axis=3), corners.max(axis=3)

    def query(self, targets: np.ndarray) -> np.ndarray:
        """RGBValues of Algorithm 1; NaN where no tetrahedron accepted the target."""
        out = np.full(targets.shape, np.nan)
        n_r, n_g, n_b = (a.size - 1 for a in self.nodes)
        for i in range(n_r):
            for j in range(n_g):
                for k in range(n_b):
                    inside = np.all((targets >= self.box_lo[i, j, k]) & (targets <= self.box_hi[i, j, k]), axis=1)
                    if not inside.any():  # no value inside the bounding box of c
                        continue
                    idx = np.flatnonzero(inside)
                    v = targets[idx]
                    for offsets in KIND_VERTEX_OFFSETS:  # divide subcube c in tetrahedrons t
                        ijk = np.array([i, j, k]) + offsets  # (4, 3) grid indices of I_0…I_3
                        XYZ_t = self.XYZ[ijk[:, 0], ijk[:, 1], ijk[:, 2]]
                        RGB_t = np.stack([self.nodes[a][ijk[:, a]] for a in range(3)], axis=1)
                        M_XYZ = (XYZ_t[1:] - XYZ_t[0]).T  # eq. 8
                        M_RGB = (RGB_t[1:] - RGB_t[0]).T  # eq. 10
                        try:
                            M_inv = np.linalg.inv(M_XYZ)
                        except np.linalg.LinAlgError:
                            continue
                        abc = (v - XYZ_t[0]) @ M_inv.T  # eq. 7
                        ok = np.all((abc >= 0) & (abc <= 1), axis=1)  # the paper's test, as written
                        out[idx[ok]] = abc[ok] @ M_RGB.T + RGB_t[0]  # eq. 9
        return out


class ScipyDelaunay:
    """scipy LinearNDInterpolator: Delaunay of the XYZ nodes → node coordinates."""

    name = "scipy_delaunay"

    def __init__(self, tlut: TetraLUT):
        self.XYZ = tlut.XYZ.reshape(-1, 3)
        self.coords = np.stack(np.meshgrid(*tlut.nodes, indexing="ij"), axis=-1).reshape(-1, 3)

    def build(self) -> None:
        """Qhull's triangulation and the barycentric transforms scipy computes lazily on first use."""
        from scipy.interpolate import LinearNDInterpolator

        self.interp = LinearNDInterpolator(self.XYZ, self.coords, fill_value=np.nan)
        _ = self.interp.tri.transform  # computed lazily on first access

    def query(self, targets: np.ndarray) -> np.ndarray:
        return self.interp(targets)


class ColourLUT3DInvert:
    """colour-science LUT3D.invert + apply on the LUT resampled to a uniform domain."""

    name = "colour_lut3d_invert"

    def __init__(self, tlut: TetraLUT):
        self.tlut = tlut

    def build(self) -> None:
        import colour

        lo, hi = self.tlut.node_bounds
        size = max(a.size for a in self.tlut.nodes)
        u = np.linspace(0.0, 1.0, size)
        grid = np.stack(np.meshgrid(u, u, u, indexing="ij"), axis=-1)
        table = forward(self.tlut, lo + grid * (hi - lo))
        self.scale = float(self.tlut.XYZ.max())
        self.lo, self.span = lo, hi - lo
        self.inverse = colour.LUT3D(table / self.scale, name="forward resampled to uniform").invert()

    def query(self, targets: np.ndarray) -> np.ndarray:
        RGB = self.inverse.apply(targets / self.scale)
        return self.lo + RGB * self.span


PEERS = (Algorithm1, ScipyDelaunay, ColourLUT3DInvert)
