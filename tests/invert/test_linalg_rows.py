"""invert.linalg.solve3_rows (the numpy reference paths' 3 × 3 solve) against the kernels' solve3."""

import numpy as np

from colorstation.invert.linalg import solve3, solve3_rows


def test_solve3_rows_is_solve3_to_the_bit_and_zero_where_singular():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(200, 3, 3))
    A[:20] = np.round(4 * A[:20])
    A[:20, 2] = A[:20, 0] + A[:20, 1]  # singular (exactly, in integers): its third row the sum of the others
    A[20:40] = np.zeros((3, 3))
    b = rng.normal(size=(200, 3))
    rows = solve3_rows(A, b)
    each = np.array([solve3(a, v) for a, v in zip(A, b)])
    assert np.array_equal(rows, each)
    assert not rows[:40].any() and np.abs(rows[40:]).sum(axis=1).min() > 0
    assert np.allclose(np.einsum("nij,nj->ni", A[40:], rows[40:]), b[40:], rtol=1e-9, atol=1e-9)
