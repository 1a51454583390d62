"""The pair's fused colour prediction (colorstation.split.predict) against its colour-science reference."""

import numpy as np
import pytest
from test_split_kernels import BLACK, synthetic_lut

from colorstation.colorimetry import XYZ_to_Lab, delta_E
from colorstation.invert import TOL, forward
from colorstation.split.predict import predict_kernel, predict_reference

XYZ_N = np.array([96.4, 100.0, 82.5])


@pytest.fixture(scope="module")
def tetra():
    return synthetic_lut(0), synthetic_lut(1, (9, 7, 8))


def _points(tetra, with_shift: bool, seed: int = 11):
    """Both projectors' values at hits of their own (n_0 = 400, n_1 = 500) and 700 points lit by a pair of them."""
    rng = np.random.default_rng(seed)
    m = 700
    u = (rng.random((400, 3)), rng.random((500, 3)))
    u[0][:20] = 0.0  # black and full drive: the LUT's corners
    u[1][:20] = 1.0
    rows = (rng.integers(0, 400, m), rng.integers(0, 500, m))
    g = rng.uniform(0.05, 0.3, (m, 2))
    ambient = np.tile(BLACK[0], (m, 1)) * rng.uniform(0.0, 2.0, (m, 1))
    shift = np.eye(3) + rng.uniform(-0.05, 0.05, (m, 2, 3, 3)) if with_shift else None
    # desired colours near and far from what the pair makes, so ΔE* spans 0 … 100
    light = sum(g[:, i, None] * forward(tetra[i], u[i][rows[i]]) for i in (0, 1))
    near = XYZ_to_Lab(ambient + light, XYZ_N)
    Lab_des = near + rng.normal(0.0, 1.0, (m, 3)) * rng.choice([0.1, 3.0, 30.0], (m, 1))
    return u, rows, g, shift, ambient, Lab_des


@pytest.mark.parametrize("metric", ["CIE 1976", "CIE 2000"])
@pytest.mark.parametrize("with_shift", [False, True])
def test_the_predict_kernel_is_colour_sciences_lab_and_delta_e(tetra, metric, with_shift):
    u, rows, g, shift, ambient, Lab_des = _points(tetra, with_shift)
    m = g.shape[0]
    idx = np.flatnonzero(np.arange(m) % 3 != 1)  # a subset: the rest must stay as it was
    out = [(np.full((m, 3), -1.0), np.full(m, -1.0)) for _ in range(2)]
    for predict, (Lab, dE) in zip((predict_kernel, predict_reference), out):
        predict(tetra, idx, u, rows, g, shift, ambient, Lab_des, XYZ_N, metric, Lab, dE)
    (Lab_k, dE_k), (Lab_r, dE_r) = out
    assert np.allclose(Lab_k, Lab_r, rtol=0, atol=TOL.lab_float64)
    assert np.allclose(dE_k, dE_r, rtol=0, atol=TOL.lab_float64)
    skipped = np.arange(m) % 3 == 1
    assert (dE_k[skipped] == -1.0).all() and (Lab_k[skipped] == -1.0).all()
    assert dE_r[idx].min() < 0.5 < 20.0 < dE_r[idx].max()


def test_the_reference_is_the_light_of_both_projectors(tetra):
    u, rows, g, shift, ambient, Lab_des = _points(tetra, True)
    m = g.shape[0]
    Lab, dE = np.empty((m, 3)), np.empty(m)
    predict_reference(tetra, np.arange(m), u, rows, g, shift, ambient, Lab_des, XYZ_N, "CIE 1976", Lab, dE)
    XYZ = ambient.copy()
    for i in (0, 1):
        XYZ += g[:, i, None] * np.einsum("nij,nj->ni", shift[:, i], forward(tetra[i], u[i][rows[i]]))
    assert np.allclose(Lab, XYZ_to_Lab(XYZ, XYZ_N), rtol=0, atol=1e-12)
    assert np.allclose(dE, delta_E(Lab, Lab_des), rtol=0, atol=1e-12)
