"""Gauss-Newton's trial points inside the current tetrahedron (kernels._inside): there F is linear, so the
kernel takes F + J·d and the moved t (kernels._linear, _moved_t) instead of interpolating again; those
must be the interpolation's own values, and a step that leaves the tetrahedron must not be taken for one."""

from __future__ import annotations

import numpy as np
import pytest

from colorstation.bench.nearest import synthetic_tetra
from colorstation.fallback.nearest import kernels
from colorstation.fallback.nearest.index import kernel_grid
from colorstation.fallback.nearest.model import forward_jacobian


@pytest.fixture(scope="module")
def lut():
    return kernel_grid(synthetic_tetra())


def test_inside_steps_give_the_interpolations_values(lut):
    grid, XYZ, box = lut
    rng = np.random.default_rng(21)
    inside = 0
    for u in rng.uniform(0.0, 1.0, (400, 3)):
        u = tuple(u)
        F, J, t, v, w = forward_jacobian(grid, XYZ, u)
        d = tuple(rng.normal(0.0, 0.01, 3))
        if not kernels._inside(t, u, d, w, box):
            continue
        inside += 1
        moved = (u[0] + d[0], u[1] + d[1], u[2] + d[2])
        F_m, J_m, t_m, v_m, w_m = forward_jacobian(grid, XYZ, moved)
        np.testing.assert_allclose(kernels._linear(F, J, d), F_m, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(kernels._moved_t(t, d, w), t_m, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.array(J), np.array(J_m), rtol=1e-12, atol=1e-12)
        assert (v, w) == (v_m, w_m)
    assert inside > 100  # most small steps stay in their tetrahedron


def test_steps_that_leave_the_tetrahedron_are_not_inside(lut):
    grid, XYZ, box = lut
    nodes = grid[0]
    u = (
        0.5 * (nodes[0, 5] + nodes[0, 6]),
        0.3 * nodes[1, 4] + 0.7 * nodes[1, 5],
        0.2 * nodes[2, 7] + 0.8 * nodes[2, 8],
    )
    _, _, t, _, w = forward_jacobian(grid, XYZ, u)
    assert kernels._inside(t, u, (0.0, 0.0, 0.0), w, box)
    onto_node = (nodes[0, 6] - u[0], 0.0, 0.0)  # _cell puts a node in the next cell
    assert not kernels._inside(t, u, onto_node, w, box)
    across = (0.0, (t[2] - t[1] + 1e-3) / w[1], 0.0)  # g's t overtakes b's: another path, another tetrahedron
    assert t[2] < t[1] + across[1] * w[1] < 1.0 and not kernels._inside(t, u, across, w, box)
    low = (0.0, 0.0, 0.0)
    _, _, t_low, _, w_low = forward_jacobian(grid, XYZ, low)
    assert not kernels._inside(t_low, low, (0.0, -1e-3, 0.0), w_low, box)  # out of the box
