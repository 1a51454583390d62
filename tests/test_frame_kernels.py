import numpy as np
import pytest

from colorstation.frame_kernels import (transported_targets_kernel, transported_targets_reference,
                                        uniform_table_lookup, uniform_table_lookup_reference)


def test_targets_kernel_matches_reference():
    rng = np.random.default_rng(3)
    n = 500
    normal = rng.normal(size=(n, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    args = (rng.uniform(0.5, 3, n), rng.uniform(0.1, 1, n), normal, np.array([0.0, 0.0, 1.0]), 0.25,
            np.array([1.0, 1.1, 0.6]), np.array([10.0, 11.0, 9.0]))
    for a, b in zip(transported_targets_kernel(*args), transported_targets_reference(*args)):
        assert np.allclose(a, b, rtol=1e-12, atol=0)


def test_uniform_lookup_matches_interp_and_keeps_nan():
    table = np.stack([np.linspace(0, 1, 101) ** p for p in (0.5, 1.0, 2.0)])
    x = np.random.default_rng(0).uniform(-0.1, 1.1, (1000, 3))
    x[5, 1] = np.nan
    got = uniform_table_lookup(x, table, 0.0, 1.0)
    ref = uniform_table_lookup_reference(x, table, 0.0, 1.0)
    assert np.isnan(got[5, 1]) and np.isnan(ref[5, 1])
    ok = ~np.isnan(ref)
    assert np.allclose(got[ok], ref[ok], atol=1e-12)


def test_compact_hits_matches_reference():
    from colorstation.frame_kernels import compact_hits, compact_hits_reference

    rng = np.random.default_rng(1)
    face_material = rng.integers(-1, 3, 50)
    face = rng.integers(-1, 50, 10000)
    cos = rng.uniform(-0.2, 1, 10000)
    cos[face < 0] = np.nan
    got = compact_hits(face, face_material, cos, 3)
    ref = compact_hits_reference(face, face_material, cos, 3)
    assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
    assert np.all(np.diff(face_material[face[got[0]]]) >= 0)
