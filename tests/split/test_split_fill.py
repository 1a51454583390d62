"""The indexed fill kernel (colorstation.split.fill) against its numpy reference, serial and parallel builds."""

import numpy as np
import pytest
from test_split_kernels import synthetic_lut

from colorstation.invert import TOL, forward
from colorstation.split.fill import SERIAL_BELOW, fill_indexed, fill_indexed_reference


@pytest.fixture(scope="module")
def tetra():
    return synthetic_lut(0), synthetic_lut(1, (9, 7, 8))


@pytest.mark.parametrize("own", [0, 1])
@pytest.mark.parametrize("k", [300, SERIAL_BELOW + 700])
def test_the_indexed_fill_is_the_reference_with_the_misses_inputs(tetra, own, k):
    rng = np.random.default_rng(5 + own + k)
    m = k + 500
    g = rng.uniform(0.5, 1.5, (m, 2))
    ambient = rng.uniform(0.0, 2.0, (m, 3))
    at = np.sort(rng.choice(m, k, replace=False))
    u_other = rng.random((k, 3))
    T = np.zeros((m, 3))
    light = forward(tetra[1 - own], u_other) * g[at, 1 - own, None]
    T[at] = light + g[at, own, None] * forward(tetra[own], rng.random((k, 3))) * rng.uniform(0.8, 1.3, (k, 1))
    got = fill_indexed(tetra, at, T, g, ambient, u_other, own)
    want = fill_indexed_reference(tetra, at, T, g, ambient, u_other, own)
    found = want[1]
    assert 0.3 < found.mean() < 0.95
    assert np.array_equal(got[1], found)
    assert np.allclose(got[0][found], want[0][found], rtol=0, atol=TOL.split_float64)
    assert np.isnan(got[0][~found]).all()
    for a, b in zip(got[2:], want[2:]):  # the nearest search's inputs at the misses
        assert np.allclose(a[~found], b[~found], rtol=1e-12, atol=1e-12)


def test_the_indexed_fill_stops_between_blocks(tetra):
    from colorstation.split.fused import FILL_BLOCK

    n = FILL_BLOCK + 10
    calls = []

    def stop():
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("cancelled")

    g = np.ones((n, 2))
    with pytest.raises(RuntimeError, match="cancelled"):
        fill_indexed(tetra, np.arange(n), np.ones((n, 3)), g, np.zeros((n, 3)), np.zeros((n, 3)), 0, stop)
    assert len(calls) == 2
