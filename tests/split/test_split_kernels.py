"""The split's building blocks on small synthetic LUTs: kernels against references, both methods."""

import numpy as np
import pytest
from scipy.optimize import minimize

from colorstation.invert import TetraLUT, forward
from colorstation.split.greedy import fill_in, greedy_split
from colorstation.split.kernels import MID, SECANT_STEP, lut_forward, project
from colorstation.split.search import _linearise, search_split

# Two additive projectors with different primaries (rows: XYZ of R, G, B at full drive) and a
# white segment, on non-cubic grids so that per-axis nodes are exercised.
PRIMARIES = (
    np.array([[60.0, 30.0, 2.0], [25.0, 60.0, 8.0], [15.0, 6.0, 80.0]]),
    np.array([[42.0, 26.0, 6.0], [35.0, 62.0, 15.0], [20.0, 12.0, 70.0]]),
)
BLACK = (np.array([0.05, 0.05, 0.06]), np.array([0.08, 0.08, 0.09]))


def synthetic_lut(i: int, shape=(7, 8, 9)) -> TetraLUT:
    nodes = [np.linspace(0.0, 1.0, n) ** 1.5 for n in shape]  # finer near black
    u = np.stack(np.meshgrid(*nodes, indexing="ij"), axis=-1)
    white = 0.2 * u.min(axis=-1, keepdims=True) * PRIMARIES[i].sum(axis=0)
    return TetraLUT.build(nodes, BLACK[i] + u @ PRIMARIES[i] + white)


@pytest.fixture(scope="module")
def tetra():
    return synthetic_lut(0), synthetic_lut(1, (9, 7, 8))


def test_kernel_interpolation_is_invert_forward(tetra):
    rng = np.random.default_rng(0)
    u = np.vstack([rng.random((500, 3)), np.eye(3), np.ones((1, 3)), np.zeros((1, 3)), np.full((1, 3), 0.5)])
    for t in tetra:
        assert np.allclose(lut_forward(t, u), forward(t, u), rtol=0, atol=1e-12)
        F, J = _linearise(t, u)
        assert np.allclose(F, forward(t, u), rtol=0, atol=1e-12)
        for c in range(3):  # secant over ±SECANT_STEP, one-sided at the faces
            hi, lo = u.copy(), u.copy()
            hi[:, c] = np.minimum(u[:, c] + SECANT_STEP, 1.0)
            lo[:, c] = np.maximum(u[:, c] - SECANT_STEP, 0.0)
            secant = (forward(t, hi) - forward(t, lo)) / (hi[:, c] - lo[:, c])[:, None]
            assert np.allclose(J[:, :, c], secant, rtol=0, atol=1e-9)


def test_projection_matches_a_general_solver():
    rng = np.random.default_rng(1)
    for _ in range(20):
        A = rng.uniform(5.0, 60.0, (3, 6))
        x_true = rng.uniform(0.05, 0.95, 6)
        b = A @ x_true
        u, ok = np.empty((1, 6)), np.zeros(1, dtype=bool)
        project(A[None], b[None], np.zeros(6), np.ones(6), u, ok, np.zeros((1, 3)))
        ref = minimize(
            lambda x: np.sum((x - MID) ** 2),
            np.full(6, MID),
            jac=lambda x: 2 * (x - MID),
            constraints=[{"type": "eq", "fun": lambda x, A=A, b=b: A @ x - b, "jac": lambda x, A=A: A}],
            bounds=[(0.0, 1.0)] * 6,
            method="SLSQP",
            options={"ftol": 1e-14, "maxiter": 500},
        )
        assert ok[0] and np.allclose(A @ u[0], b, atol=1e-8)
        assert np.allclose(u[0], ref.x, atol=1e-5)
    # out of reach: more than the whole cube gives
    A = rng.uniform(5.0, 60.0, (3, 6))
    u, ok = np.empty((1, 6)), np.zeros(1, dtype=bool)
    project(A[None], (A @ np.full(6, 1.2))[None], np.zeros(6), np.ones(6), u, ok, np.zeros((1, 3)))
    assert not ok[0]


def primary_pair_targets(tetra, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """T' (n, 3) and g (n, 2) made by each projector near one of its primaries, a different one for each:
    the sum's hue is one neither makes at that strength, so projector 1 must not follow the target's hue."""
    pairs = rng.uniform(0.0, 0.15, (n, 2, 3))
    c = rng.integers(0, 3, n)
    pairs[np.arange(n), 0, c] = rng.uniform(0.7, 1.0, n)
    pairs[np.arange(n), 1, (c + rng.integers(1, 3, n)) % 3] = rng.uniform(0.7, 1.0, n)
    g = rng.uniform(0.5, 1.5, (n, 2))
    return g[:, 0, None] * forward(tetra[0], pairs[:, 0]) + g[:, 1, None] * forward(tetra[1], pairs[:, 1]), g


def test_search_finds_splits_the_greedy_misses_and_they_are_exact(tetra):
    T, g = primary_pair_targets(tetra, 4000, np.random.default_rng(2))
    u_g, ok_g = greedy_split(tetra, T, g)
    u_s, ok_s = search_split(tetra, T, g)
    assert ok_s.mean() > 0.99  # every target has a split by construction
    assert ok_g.mean() < 0.9 * ok_s.mean()
    for u, ok in ((u_g, ok_g), (u_s, ok_s)):
        made = g[ok, 0, None] * forward(tetra[0], u[ok, 0]) + g[ok, 1, None] * forward(tetra[1], u[ok, 1])
        assert np.allclose(made, T[ok], rtol=1e-8, atol=1e-9)
        assert np.all((u[ok] >= 0) & (u[ok] <= 1))


def test_greedy_uses_projector_1_alone_when_it_can(tetra):
    g = np.array([[1.0, 0.8]])
    u_1 = np.array([[0.3, 0.4, 0.2]])
    T = forward(tetra[0], u_1) + 0.8 * BLACK[1]  # projector 2 black still lights the point
    u, ok = greedy_split(tetra, T, g)
    assert ok[0] and np.allclose(u[0, 1], 0.0) and np.allclose(u[0, 0], u_1[0], atol=1e-9)


def test_fill_in_completes_the_other_value_or_says_it_cannot(tetra):
    g = np.array([[1.0, 1.0], [1.0, 1.0]])
    u_other = np.array([[0.2, 0.3, 0.4], [0.2, 0.3, 0.4]])
    T = forward(tetra[0], u_other) + forward(tetra[1], np.array([[0.5, 0.1, 0.9], [1.0, 1.0, 1.0]]))
    T[1] *= 1.5  # beyond projector 2's white
    coords, found = fill_in(tetra, T, g, u_other, 1)
    assert found.tolist() == [True, False]
    assert np.allclose(coords[0], [0.5, 0.1, 0.9], atol=1e-9)
