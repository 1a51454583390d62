import numpy as np

from colorstation.lut.linearize import uniform_table_lookup, uniform_table_lookup_reference
from colorstation.solve.kernels import (
    add_stray_kernel,
    add_stray_reference,
    transported_targets_kernel,
    transported_targets_reference,
)


def test_targets_kernel_matches_reference():
    rng = np.random.default_rng(3)
    n = 500
    normal = rng.normal(size=(n, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    args = (
        rng.uniform(0.5, 3, n),
        rng.uniform(0.1, 1, n),
        normal,
        np.array([0.0, 0.0, 1.0]),
        0.25,
        np.array([1.0, 1.1, 0.6]),
        np.array([10.0, 11.0, 9.0]),
    )
    for a, b in zip(transported_targets_kernel(*args), transported_targets_reference(*args)):
        assert np.allclose(a, b, rtol=1e-12, atol=0)


def test_stray_light_kernel_matches_reference():
    rng = np.random.default_rng(4)
    targets, ambient, extra = (rng.uniform(0, 5, (300, 3)) for _ in range(3))
    g = rng.uniform(0.01, 0.3, 300)
    got_t, got_a, want_t, want_a = targets.copy(), ambient.copy(), targets.copy(), ambient.copy()
    add_stray_kernel(got_t, g, got_a, extra)
    add_stray_reference(want_t, g, want_a, extra)
    assert np.allclose(got_t, want_t, rtol=1e-12, atol=0) and np.allclose(got_a, want_a, rtol=1e-12, atol=0)
    assert not np.allclose(got_t, targets)  # the light was taken off the targets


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
    from colorstation.solve.kernels import compact_hits, compact_hits_reference

    rng = np.random.default_rng(1)
    face_material = rng.integers(-1, 3, 50)
    face = rng.integers(-1, 50, 10000)
    cos = rng.uniform(-0.2, 1, 10000)
    cos[face < 0] = np.nan
    got = compact_hits(face, face_material, cos, 3)
    ref = compact_hits_reference(face, face_material, cos, 3)
    assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
    assert np.all(np.diff(face_material[face[got[0]]]) >= 0)


def test_gather_hits_matches_reference():
    from colorstation.solve.kernels import gather_hits, gather_hits_reference

    rng = np.random.default_rng(2)
    N, F = 5000, 40
    face = rng.integers(0, F, N)
    args = (
        np.sort(rng.choice(N, 1200, replace=False)),
        face,
        rng.integers(0, 3, F),
        rng.uniform(1, 2, N),
        rng.uniform(0, 1, N),
        rng.normal(size=(N, 3)),
        rng.normal(size=(N, 3)),
    )
    for a, b in zip(gather_hits(*args), gather_hits_reference(*args)):
        assert np.array_equal(a, b)


def test_predict_on_object_matches_reference():
    from colorstation.solve.kernels import predict_on_object, predict_on_object_reference

    rng = np.random.default_rng(4)
    n, m, pixels_total = 300, 120, 1000
    rows = np.sort(rng.choice(n, m, replace=False))
    pixels = rng.choice(pixels_total, m, replace=False)
    args = (
        rows,
        pixels,
        rng.uniform(0, 400, (m, 3)),
        rng.uniform(0, 8, (n, 3)),
        rng.uniform(0.02, 0.3, n),
        np.array([96.4, 100.0, 82.5]),
        np.array([55.0, 40.0, -10.0]),
    )
    out = [
        (np.full((pixels_total, 3), np.nan, np.float32), np.full(pixels_total, np.nan, np.float32)) for _ in range(2)
    ]
    predict_on_object(*args, *out[0])
    predict_on_object_reference(*args, *out[1])
    for a, b in zip(*out):
        assert np.allclose(a, b, rtol=1e-5, atol=1e-4, equal_nan=True)
    assert np.isnan(out[0][1]).sum() == pixels_total - m
