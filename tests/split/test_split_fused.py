"""The fused split kernels (colorstation.split.fused) against the vectorised reference paths."""

import numpy as np
import pytest
from test_split_kernels import primary_pair_targets, synthetic_lut

import colorstation.split.search as split_search
from colorstation.invert import TOL, forward
from colorstation.split.fused import CHAIN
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


def _made(tetra, T, g, u, ok) -> bool:
    """Whether the two projectors' light at the solved points' values u makes their targets T'."""
    made = g[ok, 0, None] * forward(tetra[0], u[ok, 0]) + g[ok, 1, None] * forward(tetra[1], u[ok, 1])
    return np.allclose(made, T[ok], rtol=1e-8, atol=1e-9)


def _median_du(a, b, both) -> float:
    """The median over points solved by both of the largest |Δu| between splits a and b (n, 2, 3)."""
    return float(np.median(np.abs(a - b)[both].max(axis=(1, 2))))


def _without_and_with(tetra, T, g, keep, flag: str):
    """search_split with the keyword ``flag`` False, then True, counting steps and secants, and the
    reference with its defaults: (u, ok) of each, steps and secants {False, True} (n,), and the
    reference's (u, ok, steps, secants)."""
    runs, steps, secants = {}, {}, {}
    for on in (False, True):
        steps[on], secants[on] = np.zeros((2, len(T)), dtype=np.int64)
        runs[on] = search_split(tetra, T, g, keep, "numba", steps=steps[on], secants=secants[on], **{flag: on})
    ref_steps, ref_secants = np.zeros((2, len(T)), dtype=np.int64)
    u_r, ok_r = search_split_reference(tetra, T, g, keep, "numba", steps=ref_steps, secants=ref_secants)
    return runs[False], runs[True], steps, secants, (u_r, ok_r, ref_steps, ref_secants)


@pytest.mark.parametrize("keep", [0, 1])
def test_the_fused_search_is_the_vectorised_search(tetra, keep):
    T, g = _targets(tetra, 1500, seed=3 + keep)
    u_f, ok_f = search_split(tetra, T, g, keep, "numba")
    u_r, ok_r = search_split_reference(tetra, T, g, keep, "numba")
    assert 0.2 < ok_r.mean() < 0.9  # solved and unsolved points both exercised
    assert np.array_equal(ok_f, ok_r)
    assert np.allclose(u_f, u_r, rtol=0, atol=TOL.split_float64)
    assert _made(tetra, T, g, u_f, ok_f)


def _neighbours(tetra, chains: int, seed: int):
    """Targets along smooth paths, as neighbouring pixels give them: per chain of CHAIN points a pair of
    drives moving a little a point, some paths pushed beyond reach part of the way. T' (n, 3), g (n, 2)."""
    rng = np.random.default_rng(seed)
    n = chains * CHAIN
    start, end = rng.uniform(0.0, 1.0, (2, chains, 1, 2, 3))
    t = np.linspace(0.0, 1.0, CHAIN)[None, :, None, None]
    pairs = np.clip(start + 0.15 * t * (end - start), 0.0, 1.0).reshape(n, 2, 3)
    g = np.repeat(rng.uniform(0.5, 1.5, (chains, 2)), CHAIN, axis=0)
    T = g[:, 0, None] * forward(tetra[0], pairs[:, 0]) + g[:, 1, None] * forward(tetra[1], pairs[:, 1])
    T *= np.repeat(np.where(rng.random(chains) < 0.2, 1.4, 1.0), CHAIN)[:, None] ** t.reshape(1, CHAIN, 1).repeat(
        chains, axis=0
    ).reshape(n, 1)
    return T, g


@pytest.mark.parametrize("keep", [0, 1])
def test_warm_starts_take_fewer_steps_to_the_same_kind_of_split(tetra, keep):
    T, g = _neighbours(tetra, 40, seed=12 + keep)
    steps = {}
    runs = {}
    for warm in (False, True):
        steps[warm] = np.zeros(len(T), dtype=np.int64)
        runs[warm] = search_split(tetra, T, g, keep, "numba", warm=warm, steps=steps[warm], chord=False)
    ref_steps = np.zeros(len(T), dtype=np.int64)
    u_r, ok_r = search_split_reference(tetra, T, g, keep, "numba", warm=True, steps=ref_steps, chord=False)
    (u_c, ok_c), (u_w, ok_w) = runs[False], runs[True]
    # the reference takes the warm starts' very steps
    assert np.array_equal(ok_w, ok_r) and np.array_equal(steps[True], ref_steps)
    assert np.allclose(u_w, u_r, rtol=0, atol=TOL.split_float64)
    assert 0.5 < ok_c.mean() < 1.0  # solved and unsolved points both exercised
    assert (ok_w | ~ok_c).all()  # a warm start that does not settle is searched cold again
    assert steps[True].mean() < 0.75 * steps[False].mean()
    assert _made(tetra, T, g, u_w, ok_w)
    # mostly the same choice of split where both settle (the settle test leaves ~1e-4 in u; on these
    # paths a point moves ~1e-3 a step, and the cold search's settled point lags as much)
    both = ok_w & ok_c
    assert _median_du(u_w, u_c, both) < 2e-4


def _as_reference(u, ok, steps, secants, reference):
    """The kernel's split (u, ok) and its points' steps and secants are the reference's (u_r, ok_r, steps, secants)."""
    u_r, ok_r, ref_steps, ref_secants = reference
    assert np.array_equal(ok, ok_r)
    assert np.array_equal(steps, ref_steps) and np.array_equal(secants, ref_secants)
    assert np.allclose(u, u_r, rtol=0, atol=TOL.split_float64)


@pytest.mark.parametrize("keep", [0, 1])
def test_chord_steps_take_fewer_secants_to_nearly_the_same_split(tetra, keep):
    T, g = _neighbours(tetra, 40, seed=22 + keep)
    (u_o, ok_o), (u_n, ok_n), steps, secants, reference = _without_and_with(tetra, T, g, keep, "chord")
    _as_reference(u_n, ok_n, steps[True], secants[True], reference)  # the chord's very steps and secants
    assert 0.5 < ok_o.mean() < 1.0
    # without chord steps a secant follows every evaluation but a settled or stalled pass's last
    assert (secants[False] <= steps[False] - 1).all() and (secants[False] >= 1).any()
    assert secants[True].mean() < 0.6 * secants[False].mean()
    assert abs(int(ok_n.sum()) - int(ok_o.sum())) <= 0.01 * len(T)
    assert _made(tetra, T, g, u_n, ok_n)
    # the chord's secant was taken up to CHORD_REACH away, so the projection's direction differs a
    # little: the same split within the settle test's spread for most points
    both = ok_n & ok_o
    assert _median_du(u_n, u_o, both) < 2e-4


@pytest.mark.parametrize("keep", [0, 1])
def test_predicted_starts_settle_at_their_first_evaluation_on_nearly_the_same_split(tetra, keep):
    T, g = _neighbours(tetra, 40, seed=32 + keep)
    (u_o, ok_o), (u_n, ok_n), steps, secants, reference = _without_and_with(tetra, T, g, keep, "predict")
    _as_reference(u_n, ok_n, steps[True], secants[True], reference)  # the predicted starts' very steps
    # without predicted starts a warm point needs a QP step and a second evaluation to settle
    assert not (steps[False] == 1).any()
    assert (steps[True] == 1).mean() > 0.4 and steps[True].mean() < steps[False].mean()
    assert abs(int(ok_n.sum()) - int(ok_o.sum())) <= 0.01 * len(T)
    assert _made(tetra, T, g, u_n, ok_n)
    # a start accepted at once is the mid-light projection onto the linearised family through itself,
    # as a settled QP step is: the same split within the settle test's spread for most points
    both = ok_n & ok_o
    assert _median_du(u_n, u_o, both) < 2e-4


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
