"""The nearest kernels' cache hint: it compiles for the tables' index types and changes no result."""

from __future__ import annotations

import numba as nb
import numpy as np

from colorstation.fallback.nearest.prefetch import prefetch


@nb.njit(cache=True)
def _gather(table, data, rows, hint):
    """Σ data[table[r, 0], 1] over rows, optionally prefetching each table line and sample 2 and 1 rows ahead."""
    s = 0.0
    for i in range(rows.size):
        if hint and i + 2 < rows.size:
            prefetch(table, (rows[i + 2], 0))
        if hint and i + 1 < rows.size:
            prefetch(data, (table[rows[i + 1], 0], 0))  # an int32 index from the table, as the kernel's
        s += data[table[rows[i], 0], 1]
    return s


def test_prefetch_changes_no_result():
    rng = np.random.default_rng(5)
    data = rng.random((50_000, 3))
    table = rng.integers(0, len(data), (20_000, 3)).astype(np.int32)
    rows = rng.integers(0, len(table), 100_000)
    expected = data[table[rows, 0], 1].sum()
    assert np.isclose(_gather(table, data, rows, False), expected, rtol=1e-12)
    assert _gather(table, data, rows, True) == _gather(table, data, rows, False)
