"""The fused split kernels (colorstation.split.fused) against the vectorised reference paths."""

import numpy as np
import pytest
from test_split_kernels import primary_pair_targets, synthetic_lut

import colorstation.split.search as split_search
from colorstation.invert import TOL, forward
from colorstation.split.greedy import fill_in
from colorstation.split.search import search_split, search_split_reference


@pytest.fixture(scope="module")
def tetra():
    return synthetic_lut(0), synthetic_lut(1, (9, 7, 8))


def _targets(tetra, n: int, seed: int):
    """primary_pair_targets, the same pushed beyond reach, and random ones: T' (3n, 3), g (3n, 2)."""
    rng = np.random.default_rng(seed)
    T, g = primary_pair_targets(tetra, n, rng)
    T = np.vstack([T, 1.6 * T, rng.uniform(0.0, 120.0, (n, 3))])
    return T, np.vstack([g, g, rng.uniform(0.5, 1.5, (n, 2))])


@pytest.mark.parametrize("keep", [0, 1])
def test_the_fused_search_is_the_vectorised_search(tetra, keep):
    T, g = _targets(tetra, 1500, seed=3 + keep)
    u_f, ok_f = search_split(tetra, T, g, keep, "numba")
    u_r, ok_r = search_split_reference(tetra, T, g, keep, "numba")
    assert 0.2 < ok_r.mean() < 0.9  # solved and unsolved points both exercised
    assert np.array_equal(ok_f, ok_r)
    assert np.allclose(u_f, u_r, rtol=0, atol=TOL.split_float64)
    made = g[ok_f, 0, None] * forward(tetra[0], u_f[ok_f, 0]) + g[ok_f, 1, None] * forward(tetra[1], u_f[ok_f, 1])
    assert np.allclose(made, T[ok_f], rtol=1e-8, atol=1e-9)


def test_the_numpy_backend_runs_the_vectorised_search(tetra, monkeypatch):
    T, g = _targets(tetra, 50, seed=5)
    calls = []
    monkeypatch.setattr(split_search, "search_points", lambda *a: calls.append(a))
    search_split(tetra, T, g, 0, "numpy")
    assert calls == []


def test_the_fused_search_checks_between_blocks_and_blocks_change_nothing(tetra, monkeypatch):
    T, g = _targets(tetra, 300, seed=6)
    whole = search_split(tetra, T, g)
    monkeypatch.setattr(split_search, "BLOCK", 128)
    checks = []
    blocked = search_split(tetra, T, g, check=lambda: checks.append(1))
    assert len(checks) == -(-len(T) // 128)
    assert np.array_equal(whole[0], blocked[0]) and np.array_equal(whole[1], blocked[1])

    def stop():
        if len(checks) > 8:
            raise RuntimeError("cancelled")
        checks.append(1)

    with pytest.raises(RuntimeError, match="cancelled"):
        search_split(tetra, T, g, check=stop)


@pytest.mark.parametrize("own", [0, 1])
def test_the_fused_fill_is_the_vectorised_fill(tetra, own):
    rng = np.random.default_rng(8 + own)
    n = 3000
    u_other = rng.random((n, 3))
    g = rng.uniform(0.5, 1.5, (n, 2))
    light = forward(tetra[1 - own], u_other) * g[:, 1 - own, None]
    T = light + g[:, own, None] * forward(tetra[own], rng.random((n, 3))) * rng.uniform(0.8, 1.3, (n, 1))
    T[:5] = np.nan  # not found, as invert gives
    g[5:10, own] = 0.0
    coords_f, found_f = fill_in(tetra, T, g, u_other, own, "numba")
    with np.errstate(divide="ignore", invalid="ignore"):  # g_own = 0: not found
        coords_r, found_r = fill_in(tetra, T, g, u_other, own, "numpy")
    assert 0.3 < found_r.mean() < 0.95
    assert np.array_equal(found_f, found_r) and not found_f[:10].any()
    assert np.allclose(coords_f[found_f], coords_r[found_r], rtol=0, atol=TOL.split_float64)
    assert np.isnan(coords_f[~found_f]).all()
