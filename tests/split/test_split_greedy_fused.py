"""The fused greedy split (colorstation.split.greedy_fused) against its array path, greedy_split_reference."""

import numpy as np
import pytest
from test_split_fused import _targets
from test_split_kernels import synthetic_lut

from colorstation.invert import TOL, forward
from colorstation.split.greedy import greedy_split, greedy_split_reference


@pytest.fixture(scope="module")
def tetra():
    return synthetic_lut(0), synthetic_lut(1, (9, 7, 8))


# the numpy inversion scans every tetrahedron per target: fewer targets keep the test short
@pytest.mark.parametrize(("reference", "n"), [("numba", 1500), ("numpy", 300)])
def test_the_fused_greedy_is_the_array_greedy(tetra, reference, n):
    T, g = _targets(tetra, n, seed=11)
    # projector 1 alone, steps 4 + eq. 22–23, and beyond reach all occur; NaN, zero and negative targets too
    T = np.vstack([T, [[np.nan, 1.0, 1.0], [0.0, 0.0, 0.0], [-5.0, 2.0, 1.0]]])
    g = np.vstack([g, [[1.0, 1.0], [0.7, 1.2], [1.0, 0.5]]])
    u_f, ok_f = greedy_split(tetra, T, g, "numba")
    u_r, ok_r = greedy_split_reference(tetra, T, g, reference)
    assert 0.2 < ok_r.mean() < 0.9  # solved and unsolved points both exercised
    assert np.array_equal(ok_f, ok_r)
    assert np.allclose(u_f, u_r, rtol=0, atol=TOL.split_float64)
    made = g[ok_f, 0, None] * forward(tetra[0], u_f[ok_f, 0]) + g[ok_f, 1, None] * forward(tetra[1], u_f[ok_f, 1])
    assert np.allclose(made, T[ok_f], rtol=1e-8, atol=1e-9)


def test_an_unsolved_point_keeps_the_clipped_leader_and_black_follower(tetra):
    T, g = _targets(tetra, 300, seed=12)
    u, ok = greedy_split(tetra, T, g, "numba")
    assert (~ok).sum() > 50
    assert np.all(u[~ok, 1] == 0.0)
    # the step-4 colour is in projector 1's gamut and lights the point: not all black
    assert np.all((u[~ok, 0] >= 0) & (u[~ok, 0] <= 1)) and np.any(u[~ok, 0] > 0.1)


def test_no_points_give_empty_results(tetra):
    u, ok = greedy_split(tetra, np.zeros((0, 3)), np.ones((0, 2)), "numba")
    assert u.shape == (0, 2, 3) and ok.shape == (0,)
