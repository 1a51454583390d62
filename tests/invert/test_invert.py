"""TetraLUT, forward interpolation and the inversion contract (numba backend, numpy reference)."""

from __future__ import annotations

import numpy as np
import pytest

from colorstation.bench.synthetic import coherent_targets, synthetic_XYZ
from colorstation.invert import TOL, InversionError, TetraLUT, forward, invert, invert_with_tetra


def _lut(shape=(6, 5, 7), exponents=(1.4, 1.3, 1.5), fn=synthetic_XYZ):
    nodes = tuple(np.linspace(0.0, 1.0, n) ** e for n, e in zip(shape, exponents))
    return nodes, fn(np.stack(np.meshgrid(*nodes, indexing="ij"), axis=-1))


@pytest.fixture(scope="module")
def tlut():
    """Non-uniform, non-cubic (6×5×7) grid of the non-additive synthetic projector."""
    return TetraLUT.build(*_lut())


def _scale(tlut):
    return np.abs(tlut.XYZ).max()


def test_build_structure(tlut):
    assert tlut.n_tetrahedra == 6 * 5 * 4 * 6
    assert tlut.vertex_XYZ.shape == (tlut.n_tetrahedra, 4, 3)
    assert not tlut.degenerate.any() and not tlut.folded and tlut.exclusive.all()
    # every tetrahedron runs from its cell's vertex 000 to 111
    np.testing.assert_array_equal(tlut.vertex_RGB[:, 3] - tlut.vertex_RGB[:, 0] > 0, True)
    # M_XYZ⁻¹ inverts eq. 8
    M = np.swapaxes(tlut.vertex_XYZ[:, 1:] - tlut.vertex_XYZ[:, :1], 1, 2)
    np.testing.assert_allclose(M @ tlut.M_XYZ_inv, np.broadcast_to(np.eye(3), M.shape), atol=1e-9)
    assert not tlut.XYZ.flags.writeable and not tlut.index.tetra.flags.writeable


def test_face_neighbours(tlut):
    nb = tlut.neighbours
    assert (nb < 0).sum() == 2 * 2 * (5 * 4 + 5 * 6 + 4 * 6)  # two triangles per square of the box surface
    t, k = np.nonzero(nb >= 0)
    other = nb[t, k]
    assert np.all(np.any(nb[other] == t[:, None], axis=1))  # symmetric
    for ti, ki, oi in zip(t[::37], k[::37], other[::37]):
        face = np.delete(tlut.vertex_RGB[ti], ki, axis=0)
        assert all(np.any(np.all(tlut.vertex_RGB[oi] == v, axis=1)) for v in face)


def test_build_does_not_freeze_callers_arrays():
    nodes, XYZ = _lut()
    TetraLUT.build(nodes, XYZ)
    assert XYZ.flags.writeable and nodes[0].flags.writeable


def test_forward_matches_colour_on_uniform_grid():
    from colour.algebra import table_interpolation_tetrahedral

    nodes, XYZ = _lut(shape=(7, 7, 7), exponents=(1, 1, 1))
    t = TetraLUT.build(nodes, XYZ)
    rng = np.random.default_rng(1)
    c = np.concatenate(
        [
            rng.random((500, 3)),
            np.round(rng.random((200, 3)) * 6) / 6,  # nodes, edges, faces
            np.repeat(rng.random((50, 1)), 3, axis=1),
            [[0, 0, 0], [1, 1, 1], [1, 0, 1]],
        ]
    )
    np.testing.assert_allclose(forward(t, c), table_interpolation_tetrahedral(c, XYZ), rtol=1e-12, atol=1e-12)


def test_forward_nodes_nan_and_shape(tlut):
    grid = np.stack(np.meshgrid(*tlut.nodes, indexing="ij"), axis=-1)
    np.testing.assert_allclose(forward(tlut, grid), tlut.XYZ, rtol=1e-13, atol=1e-13)  # (…, 3) in, (…, 3) out
    out = forward(tlut, [[np.nan, 0.5, 0.5], [0.5, 0.5, 0.5]])
    assert np.isnan(out[0]).all() and np.isfinite(out[1]).all()
    with pytest.raises(InversionError):
        forward(tlut, np.zeros((4, 2)))


def test_round_trip_forward_of_invert(tlut):
    rng = np.random.default_rng(2)
    lo, hi = tlut.node_bounds
    targets = forward(tlut, lo + rng.random((3000, 3)) * (hi - lo))  # in gamut
    coords, found = invert(tlut, targets)
    assert found.all()
    np.testing.assert_allclose(forward(tlut, coords), targets, atol=TOL.roundtrip_XYZ * _scale(tlut))


def test_invert_of_forward_recovers_coords(tlut):
    rng = np.random.default_rng(3)
    lo, hi = tlut.node_bounds
    c = lo + rng.random((3000, 3)) * (hi - lo)
    coords, found = invert(tlut, forward(tlut, c))
    assert found.all()
    np.testing.assert_allclose(coords, c, atol=TOL.coords_float64)


def test_boundary_targets_found(tlut):
    """Forward images of points with a channel at its lowest or highest node lie on the gamut surface."""
    rng = np.random.default_rng(4)
    lo, hi = tlut.node_bounds
    c = lo + rng.random((1200, 3)) * (hi - lo)
    axis, side = np.arange(1200) % 3, (np.arange(1200) // 3) % 2
    c[np.arange(1200), axis] = np.where(side == 0, lo[axis], hi[axis])
    corners = lo + np.array(np.meshgrid([0, 1], [0, 1], [0, 1])).reshape(3, -1).T * (hi - lo)
    c = np.concatenate([c, corners])
    coords, found = invert(tlut, forward(tlut, c))
    assert found.all()
    np.testing.assert_allclose(coords, c, atol=TOL.coords_float64)


def test_out_of_gamut_not_found(tlut):
    targets, _, in_gamut = coherent_targets(tlut, 3000, out_fraction=0.4)  # highlights, saturated, beyond faces
    extra = np.array([[-1.0, -1.0, -1.0], [0.0, 0.0, 0.0], [1e6, 0.0, 0.0]])  # below black, far out
    coords, found = invert(tlut, np.concatenate([targets[~in_gamut], extra]))
    assert not found.any() and np.isnan(coords).all()


def test_inside_needs_the_sum_condition():
    """α = β = γ = 0.5 passes 'each in [0, 1]' but is outside the tetrahedron (and the gamut)."""
    nodes = (np.array([0.0, 1.0]),) * 3
    XYZ = np.stack(np.meshgrid(*nodes, indexing="ij"), axis=-1) * 50.0 + 1.0  # one cell, XYZ = 50 RGB + 1
    t = TetraLUT.build(nodes, XYZ)
    V = t.vertex_XYZ[0]  # kind 0: 000, 100, 110, 111
    target = V[0] + 0.5 * ((V[1] - V[0]) + (V[2] - V[0]) + (V[3] - V[0]))
    abc = t.M_XYZ_inv[0] @ (target - V[0])
    assert np.all((abc >= 0) & (abc <= 1)) and abc.sum() > 1
    for backend in ("numba", "numpy"):
        _, found = invert(t, target[None], backend=backend)
        assert not found[0]


def test_nan_and_inf_targets(tlut):
    y = forward(tlut, np.full((4, 3), 0.5))
    y[1, 0], y[2] = np.nan, np.nan
    y[3, 2] = np.inf
    for backend in ("numba", "numpy"):
        coords, found = invert(tlut, y, backend=backend)
        np.testing.assert_array_equal(found, [True, False, False, False])
        assert np.isnan(coords[1:]).all()


def test_shapes_and_argument_errors(tlut):
    y = forward(tlut, np.full((2, 5, 3), 0.4))
    coords, found = invert(tlut, y)
    assert coords.shape == (2, 5, 3) and found.shape == (2, 5) and found.all()
    assert invert(tlut, np.empty((0, 3)))[0].shape == (0, 3)
    with pytest.raises(InversionError, match="backend"):
        invert(tlut, y, backend="cuda")
    with pytest.raises(InversionError, match="shape"):
        invert(tlut, np.zeros((3, 4)))


@pytest.mark.parametrize(
    "nodes, XYZ, message",
    [
        ((np.array([0.0, 1.0]), np.array([0.0, 1.0])), np.zeros((2, 2, 3)), "three"),
        ((np.array([0.0, 0.5, 0.5]),) + (np.array([0.0, 1.0]),) * 2, np.zeros((3, 2, 2, 3)), "increasing"),
        ((np.array([0.0, 1.0]),) * 3, np.zeros((2, 2, 3, 3)), "shape"),
        ((np.array([0.0, 1.0]),) * 3, np.full((2, 2, 2, 3), np.nan), "NaN"),
    ],
)
def test_build_rejects_bad_luts(nodes, XYZ, message):
    with pytest.raises(InversionError, match=message):
        TetraLUT.build(nodes, XYZ)


def test_degenerate_tetrahedra_flagged_and_skipped():
    """A clipped red channel (no change above drive 0.5) makes flat cells; they are never picked."""
    nodes, XYZ = _lut(shape=(5, 4, 4), fn=lambda d: synthetic_XYZ(np.minimum(d, [0.5, 1.0, 1.0])))
    t = TetraLUT.build(nodes, XYZ)
    assert t.degenerate.any() and not np.isin(np.flatnonzero(t.degenerate), t.index.tetra).any()
    rng = np.random.default_rng(5)
    c = rng.random((500, 3)) * [0.5, 1.0, 1.0]
    coords, tet = invert_with_tetra(t, forward(t, c))
    assert (tet >= 0).all() and not t.degenerate[tet].any()
    np.testing.assert_allclose(forward(t, coords), forward(t, c), atol=TOL.roundtrip_XYZ * _scale(t))


def test_bin_index_lists_every_containing_tetrahedron(tlut):
    """Conservative index: each tetrahedron holding a target (within the cull margin) is in its bin."""
    rng = np.random.default_rng(6)
    lo, hi = tlut.node_bounds
    y = forward(tlut, lo + rng.random((400, 3)) * (hi - lo)) * rng.uniform(0.97, 1.03, (400, 3))
    abc = np.einsum("tij,ntj->nti", tlut.M_XYZ_inv, y[:, None] - tlut.vertex_XYZ[None, :, 0])
    m = np.minimum(abc.min(axis=2), 1 - abc.sum(axis=2))
    bins = tlut.index.locate(y)
    ix = tlut.index
    for q in range(y.shape[0]):
        holders = np.flatnonzero(m[q] >= -TOL.cull_margin / 2)
        if holders.size:
            assert bins[q] >= 0
            assert np.isin(holders, ix.tetra[ix.start[bins[q]] : ix.start[bins[q] + 1]]).all()


def test_folded_lut_flags_overlaps():
    nodes, XYZ = _lut(shape=(5, 5, 5))
    XYZ[2, 2, 2] = XYZ[3, 3, 3] * 1.05  # pushes a node past its neighbour
    t = TetraLUT.build(nodes, XYZ)
    assert t.folded and not t.exclusive.all()
    # a tetrahedron of inverted orientation overlaps others: it cannot be exclusive
    assert not t.exclusive[t.orientation == -1].any()
