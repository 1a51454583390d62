"""Small dense linear algebra for numba kernels: the one 3 × 3 solve the searches share, and the same over
rows for the numpy reference paths."""

from __future__ import annotations

import numba as nb
import numpy as np

SINGULAR = 1e-14
"""A is taken as singular where |det A| ≤ SINGULAR · |A₀₀ A₁₁ A₂₂| (far below any step the searches take)."""


@nb.njit(cache=True, inline="always", error_model="numpy")
def solve3(A, b):
    """x = A⁻¹ b by Cramer's rule, as a 3-tuple; (0, 0, 0) where A is singular.

    A : 3 × 3, a (3, 3) array or three rows (tuples); b : 3 values.
    Used by the nearest fallback's Gauss-Newton step and the split's QP.
    """
    c00 = A[1][1] * A[2][2] - A[1][2] * A[2][1]
    c01 = A[1][2] * A[2][0] - A[1][0] * A[2][2]
    c02 = A[1][0] * A[2][1] - A[1][1] * A[2][0]
    det = A[0][0] * c00 + A[0][1] * c01 + A[0][2] * c02
    if not abs(det) > SINGULAR * abs(A[0][0] * A[1][1] * A[2][2]):
        return (0.0, 0.0, 0.0)
    c10 = A[0][2] * A[2][1] - A[0][1] * A[2][2]
    c11 = A[0][0] * A[2][2] - A[0][2] * A[2][0]
    c12 = A[0][1] * A[2][0] - A[0][0] * A[2][1]
    c20 = A[0][1] * A[1][2] - A[0][2] * A[1][1]
    c21 = A[0][2] * A[1][0] - A[0][0] * A[1][2]
    c22 = A[0][0] * A[1][1] - A[0][1] * A[1][0]
    return (
        (c00 * b[0] + c10 * b[1] + c20 * b[2]) / det,
        (c01 * b[0] + c11 * b[1] + c21 * b[2]) / det,
        (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det,
    )


def solve3_rows(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`solve3` over rows: x (n, 3) for A (n, 3, 3), b (n, 3), zeros where A is singular; the same
    arithmetic in the same order, so the result equals the kernel's to the bit."""
    c00 = A[:, 1, 1] * A[:, 2, 2] - A[:, 1, 2] * A[:, 2, 1]
    c01 = A[:, 1, 2] * A[:, 2, 0] - A[:, 1, 0] * A[:, 2, 2]
    c02 = A[:, 1, 0] * A[:, 2, 1] - A[:, 1, 1] * A[:, 2, 0]
    det = A[:, 0, 0] * c00 + A[:, 0, 1] * c01 + A[:, 0, 2] * c02
    regular = np.abs(det) > SINGULAR * np.abs(A[:, 0, 0] * A[:, 1, 1] * A[:, 2, 2])
    c10 = A[:, 0, 2] * A[:, 2, 1] - A[:, 0, 1] * A[:, 2, 2]
    c11 = A[:, 0, 0] * A[:, 2, 2] - A[:, 0, 2] * A[:, 2, 0]
    c12 = A[:, 0, 1] * A[:, 2, 0] - A[:, 0, 0] * A[:, 2, 1]
    c20 = A[:, 0, 1] * A[:, 1, 2] - A[:, 0, 2] * A[:, 1, 1]
    c21 = A[:, 0, 2] * A[:, 1, 0] - A[:, 0, 0] * A[:, 1, 2]
    c22 = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.stack(
            [
                (c00 * b[:, 0] + c10 * b[:, 1] + c20 * b[:, 2]) / det,
                (c01 * b[:, 0] + c11 * b[:, 1] + c21 * b[:, 2]) / det,
                (c02 * b[:, 0] + c12 * b[:, 1] + c22 * b[:, 2]) / det,
            ],
            axis=1,
        )
    return np.where(regular[:, None], x, 0.0)
