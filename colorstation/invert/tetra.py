"""TetraLUT: the six-tetrahedra subdivision of an RGB→XYZ LUT, precomputed once.

Every cell of the rectilinear node grid is split into the six tetrahedra of
Kirk (2006) / Hung (1993), the subdivision of colour-science's
``table_interpolation_tetrahedral``: the tetrahedron holding a point is chosen
by the ordering of its fractional cell coordinates, and each runs from the
cell's vertex 000 along one axis, then a second, to vertex 111. Per
tetrahedron the build stores the vertex XYZ and node coordinates, M_XYZ⁻¹
(eq. 8; degenerate ones flagged), M_RGB (eq. 10), and the bin index
(``binindex.BinIndex``) that lets a target test only a few tetrahedra.

Tetrahedron ``t`` of cell ``(i, j, k)`` (lower corner) and kind ``s`` (row
``s`` of ``KIND_AXES``) has index ``t = ((i·(N_g−1) + j)·(N_b−1) + k)·6 + s``;
ties between containing tetrahedra go to the lowest index (see ``invert``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from colorstation.errors import InversionError
from colorstation.invert.binindex import BinIndex, build_bin_index, separating_gap, tetra_axes
from colorstation.invert.tolerances import TOL

KIND_AXES = np.array([[0, 1, 2], [0, 2, 1], [2, 0, 1], [1, 0, 2], [1, 2, 0], [2, 1, 0]])
"""(6, 3) axis order of each kind: vertices 000 → +e_a0 → +e_a0+e_a1 → 111.

Kind s holds the points whose fractional coordinates satisfy
t[a0] ≥ t[a1] ≥ t[a2], in the order of colour-science's np.select.
"""

WALK = 4
"""Tetrahedra the fast backends try along ``neighbours`` from the previous pixel's
one before they scan the target's bin (a walk usually ends in 1–2 steps)."""

PACK = 24
"""Floats per tetrahedron in ``TetraLUT.packed``: X0 (3), M_XYZ⁻¹ (9, row-major),
I0 (3), M_RGB (9, row-major) — the operands of eq. 7 and eq. 9."""


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def _kind_vertex_offsets() -> np.ndarray:
    """(6, 4, 3) int: cell-corner offsets of the four vertices of each kind."""
    offsets = np.zeros((6, 4, 3), dtype=np.int64)
    for s, axes in enumerate(KIND_AXES):
        offsets[s, 1, axes[0]] = 1
        offsets[s, 2, axes[:2]] = 1
        offsets[s, 3] = 1
    return offsets


KIND_VERTEX_OFFSETS = _kind_vertex_offsets()


@dataclass(frozen=True, eq=False)
class TetraLUT:
    """Six-tetrahedra subdivision of an RGB→XYZ LUT with inverses and a bin index.

    Attributes
    ----------
    nodes : tuple of three (N_a,) float64
        Strictly increasing node coordinates of the R, G and B axes (drive values).
    XYZ : (N_r, N_g, N_b, 3) float64
        The LUT, cd/m² (any consistent unit).
    vertex_RGB, vertex_XYZ : (n_tet, 4, 3) float64
        Node coordinates and XYZ of the vertices I_0…I_3 of every tetrahedron.
    M_XYZ_inv : (n_tet, 3, 3) float64
        Inverse of eq. 8; zero for degenerate tetrahedra.
    M_RGB : (n_tet, 3, 3) float64
        Eq. 10.
    degenerate : (n_tet,) bool
        |det M_XYZ| ≤ TOL.degenerate · |e1||e2||e3|: never reported as containing a target.
    orientation : (n_tet,) int8
        sign(det M_XYZ · det M_RGB); 0 for degenerate tetrahedra.
    exclusive : (n_tet,) bool
        No other tetrahedron's interior overlaps this one (separating-axis test on
        every pair that shares a bin): a target strictly inside it has no other
        containing tetrahedron, so backends may stop searching there.
    neighbours : (n_tet, 4) int32
        Tetrahedron across the face opposite vertex I_k (where that vertex's
        barycentric, δ = 1 − α − β − γ for I_0, α, β, γ for I_1…I_3, turns
        negative); −1 on the gamut surface. Backends walk along it from the
        previous pixel's tetrahedron (the subdivision is conforming: adjacent
        cells split their common face along the same diagonal).
    index : BinIndex
        Candidate lists of the rectilinear bins of the target space.
    """

    nodes: tuple[np.ndarray, np.ndarray, np.ndarray]
    XYZ: np.ndarray
    vertex_RGB: np.ndarray
    vertex_XYZ: np.ndarray
    M_XYZ_inv: np.ndarray
    M_RGB: np.ndarray
    degenerate: np.ndarray
    orientation: np.ndarray
    exclusive: np.ndarray
    neighbours: np.ndarray
    index: BinIndex

    @property
    def n_tetrahedra(self) -> int:
        """Number of tetrahedra, 6 (N_r−1)(N_g−1)(N_b−1)."""
        return self.vertex_RGB.shape[0]

    @property
    def folded(self) -> bool:
        """True when non-degenerate tetrahedra have both orientations (the LUT folds)."""
        o = self.orientation[self.orientation != 0]
        return bool(o.size) and bool(np.any(o != o[0]))

    @cached_property
    def packed(self) -> np.ndarray:
        """(n_tet, PACK) float64: X0, M_XYZ⁻¹, I0, M_RGB per tetrahedron, for kernels."""
        n = self.n_tetrahedra
        return _readonly(
            np.concatenate(
                [self.vertex_XYZ[:, 0], self.M_XYZ_inv.reshape(n, 9), self.vertex_RGB[:, 0], self.M_RGB.reshape(n, 9)],
                axis=1,
            )
        )

    @cached_property
    def node_bounds(self) -> np.ndarray:
        """(2, 3) float64: lowest and highest node of each axis (coordinates are clipped to it)."""
        return _readonly(np.array([[a[0] for a in self.nodes], [a[-1] for a in self.nodes]]))

    @classmethod
    def build(cls, nodes, XYZ, bins_per_cell: float = 3.0) -> TetraLUT:
        """Subdivide, invert eq. 8 per tetrahedron and index the tetrahedra.

        Parameters
        ----------
        nodes : sequence of three (N_a,) float, N_a ≥ 2, strictly increasing
            Rectilinear grid (need not be uniform), node units (drive 0…1).
        XYZ : (N_r, N_g, N_b, 3) float
            Forward LUT values at the nodes, finite.
        bins_per_cell : float
            Bins per axis per LUT cell of the bin index (see ``build_bin_index``).

        Raises
        ------
        InversionError
            Malformed nodes or table.
        """
        nodes = _check_nodes(nodes)
        shape = tuple(a.size for a in nodes)
        XYZ = np.array(XYZ, dtype=np.float64)  # own copy, made read-only
        if XYZ.shape != shape + (3,):
            raise InversionError(
                f"LUT table has shape {XYZ.shape}", key="XYZ", expected=f"{shape + (3,)} to match the nodes"
            )
        if not np.all(np.isfinite(XYZ)):
            raise InversionError(
                "LUT table holds NaN or infinite values", key="XYZ", expected="finite XYZ at every node"
            )
        cells = np.stack(np.meshgrid(*[np.arange(n - 1) for n in shape], indexing="ij"), -1).reshape(-1, 1, 1, 3)
        corner = (cells + KIND_VERTEX_OFFSETS[None]).reshape(-1, 4, 3)  # (n_tet, 4, 3)
        vertex_XYZ = XYZ[corner[..., 0], corner[..., 1], corner[..., 2]]
        vertex_RGB = np.stack([nodes[a][corner[..., a]] for a in range(3)], axis=-1)
        M_XYZ = np.swapaxes(vertex_XYZ[:, 1:] - vertex_XYZ[:, :1], 1, 2)  # eq. 8, columns X_i − X_0
        M_RGB = np.swapaxes(vertex_RGB[:, 1:] - vertex_RGB[:, :1], 1, 2)  # eq. 10
        det = np.linalg.det(M_XYZ)
        edge_box = np.prod(np.linalg.norm(M_XYZ, axis=1), axis=1)
        degenerate = ~(np.abs(det) > TOL.degenerate * edge_box)
        M_inv = np.zeros_like(M_XYZ)
        M_inv[~degenerate] = np.linalg.inv(M_XYZ[~degenerate])
        orientation = (np.sign(det) * np.sign(np.linalg.det(M_RGB))).astype(np.int8)
        orientation[degenerate] = 0
        index = build_bin_index(XYZ, vertex_XYZ, M_inv, degenerate, bins_per_cell)
        exclusive = _exclusive(vertex_XYZ, M_inv, degenerate, index)
        node_id = (corner[..., 0] * shape[1] + corner[..., 1]) * shape[2] + corner[..., 2]
        return cls(
            nodes=tuple(_readonly(a) for a in nodes),
            XYZ=_readonly(XYZ),
            vertex_RGB=_readonly(vertex_RGB),
            vertex_XYZ=_readonly(vertex_XYZ),
            M_XYZ_inv=_readonly(M_inv),
            M_RGB=_readonly(M_RGB),
            degenerate=_readonly(degenerate),
            orientation=_readonly(orientation),
            exclusive=_readonly(exclusive),
            neighbours=_readonly(_face_neighbours(node_id)),
            index=index,
        )

    @classmethod
    def cached_build(cls, nodes, XYZ) -> TetraLUT:
        """:meth:`build` through the user cache (``colorstation.cache``): seconds saved per LUT and run.

        Keyed by the nodes, the table and the source of the build's modules;
        the result is the same object ``build`` returns (read-only arrays).
        """
        from colorstation.cache.store import cached

        return cached(
            "tetra",
            {"nodes": tuple(nodes), "XYZ": np.asarray(XYZ, dtype=np.float64)},
            lambda: cls.build(nodes, XYZ),
            cls=cls,
            code=(__name__, "colorstation.invert.binindex", "colorstation.invert.tolerances"),
        )


def _check_nodes(nodes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if len(nodes) != 3:
        raise InversionError(f"{len(nodes)} node axes given", key="nodes", expected="three (R, G, B)")
    out = []
    for name, a in zip("RGB", nodes):
        a = np.array(a, dtype=np.float64)
        if a.ndim != 1 or a.size < 2 or not np.all(np.isfinite(a)) or not np.all(np.diff(a) > 0):
            raise InversionError(
                f"{name} nodes are not a strictly increasing finite 1-D array",
                key=f"nodes[{name}]",
                expected="at least two increasing values",
            )
        out.append(a)
    return tuple(out)


def _face_neighbours(node_id: np.ndarray) -> np.ndarray:
    """(n_tet, 4) int32: tetrahedron sharing the face opposite each vertex, −1 if none.

    node_id : (n_tet, 4) int64, grid node of each vertex.
    """
    n_tet = node_id.shape[0]
    n_nodes = int(node_id.max()) + 1
    faces = np.sort(np.stack([np.delete(node_id, k, axis=1) for k in range(4)], axis=1), axis=2)  # (n_tet, 4, 3)
    key = ((faces[..., 0] * n_nodes + faces[..., 1]) * n_nodes + faces[..., 2]).reshape(-1)
    order = np.argsort(key, kind="stable")
    pair = np.flatnonzero(key[order][1:] == key[order][:-1])  # a face is shared by two at most
    neighbours = np.full(4 * n_tet, -1, dtype=np.int64)
    first, second = order[pair], order[pair + 1]
    neighbours[first], neighbours[second] = second // 4, first // 4
    return neighbours.reshape(n_tet, 4).astype(np.int32)


def _exclusive(
    vertex_XYZ: np.ndarray, M_inv: np.ndarray, degenerate: np.ndarray, index: BinIndex, chunk: int = 1 << 15
) -> np.ndarray:
    """(n_tet,) bool: no tetrahedron sharing a bin with t overlaps t's interior.

    A target inside t lies in a bin that lists t and every other tetrahedron
    that could contain it, so checking the pairs that share a bin suffices.
    Degenerate tetrahedra are in no bin and are not exclusive.
    """
    counts = np.diff(index.start)
    # all ordered pairs (a, b), a < b, of entries sharing a bin
    owner = np.repeat(np.arange(counts.size), counts)
    first = index.start[owner]
    rep = counts[owner]
    a = np.repeat(index.tetra, rep)
    b = index.tetra[np.repeat(first, rep) + (np.arange(rep.sum()) - np.repeat(np.cumsum(rep) - rep, rep))]
    keep = a < b
    pair = np.unique(a[keep].astype(np.int64) * vertex_XYZ.shape[0] + b[keep])
    a, b = pair // vertex_XYZ.shape[0], pair % vertex_XYZ.shape[0]
    overlapping = np.zeros(vertex_XYZ.shape[0], dtype=bool)
    for s in range(0, a.size, chunk):
        pa, pb = a[s : s + chunk], b[s : s + chunk]
        sep = _separated(vertex_XYZ, M_inv, pa, pb)
        overlapping[pa[~sep]] = True
        overlapping[pb[~sep]] = True
    return ~overlapping & ~degenerate


def _separated(vertex_XYZ: np.ndarray, M_inv: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k,) bool: tetrahedra a[i] and b[i] have disjoint interiors (separating-axis test).

    The face normals are tested first through barycentrics: b lies beyond a's
    face i when all its vertices have λ_i ≤ TOL.separation in a (eq. 7), and
    the same with a and b swapped; the 36 edge-edge cross products, where the
    overlap must stay below TOL.separation of the pair's size, follow on what
    remains. Touching along a face, edge or vertex counts as separated.
    """
    sep = _beyond_face(vertex_XYZ, M_inv, a, b) | _beyond_face(vertex_XYZ, M_inv, b, a)
    rest = np.flatnonzero(~sep)
    A, B = vertex_XYZ[a[rest]], vertex_XYZ[b[rest]]
    _, ea = tetra_axes(A)
    _, eb = tetra_axes(B)
    cross = np.cross(ea[:, :, None, :], eb[:, None, :, :]).reshape(-1, 36, 3)
    size = np.ptp(np.concatenate([A, B], axis=1), axis=1).max(axis=1)
    sep[rest] = separating_gap(A, B, cross) >= -TOL.separation * size
    return sep


def _beyond_face(vertex_XYZ: np.ndarray, M_inv: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k,) bool: all vertices of b[i] lie on the outer side of one face plane of a[i]."""
    d = vertex_XYZ[b] - vertex_XYZ[a, :1]  # (k, 4, 3)
    abc = d @ np.swapaxes(M_inv[a], 1, 2)  # eq. 7 per vertex of b
    bary = np.concatenate([abc, 1.0 - abc.sum(axis=2, keepdims=True)], axis=2)  # (k, 4 vertices, 4)
    return np.any(bary.max(axis=1) <= TOL.separation, axis=1)
