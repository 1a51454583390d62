"""Per-pixel falloff correction of the transported targets, numba and its numpy reference.

For each pixel q (full-resolution coordinates u, v): M_k(q) = Σ_t x^i y^j A[t]
(colorstation.lut.uniformity), the target in LUT_k space M_k(q)⁻¹ T (eq. 15
with the falloff) and the falloff's scalar part (the Y it gives the LUT's
white), one pass without (n, 3, 3) temporaries.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(parallel=True, cache=True)
def corrected_targets_kernel(u, v, x_scale, y_scale, powers, A, white, targets):
    """M_k(q)⁻¹ T and the luminance gain of every pixel.

    u, v : (n,) float64 pixel coordinates; x_scale, y_scale : (2,) offset and
    half size, x = (u − x_scale[0]) / x_scale[1] (likewise y); powers : (T, 2)
    int64 exponents (i, j) of the terms x^i y^j; A : (T, 3, 3) float64 the
    term matrices; white : (3,) LUT_k's white XYZ; targets : (n, 3) T in LUT_k
    space without the falloff.

    Returns (n, 3) float64 corrected targets and (n,) float64 gains.
    """
    n = u.shape[0]
    out = np.empty((n, 3))
    gain = np.empty(n)
    for q in numba.prange(n):
        x = (u[q] - x_scale[0]) / x_scale[1]
        y = (v[q] - y_scale[0]) / y_scale[1]
        M = np.zeros((3, 3))
        for t in range(powers.shape[0]):
            w = x ** powers[t, 0] * y ** powers[t, 1]
            for a in range(3):
                for b in range(3):
                    M[a, b] += w * A[t, a, b]
        out[q] = _solve3(M, targets[q])
        gain[q] = (M[1, 0] * white[0] + M[1, 1] * white[1] + M[1, 2] * white[2]) / white[1]
    return out, gain


@numba.njit(cache=True)
def _solve3(M, b):
    """M⁻¹ b of a 3 × 3 matrix by Cramer's rule (M is close to a multiple of the identity)."""
    c0 = M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1]
    c1 = M[1, 2] * M[2, 0] - M[1, 0] * M[2, 2]
    c2 = M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]
    det = M[0, 0] * c0 + M[0, 1] * c1 + M[0, 2] * c2
    x = np.empty(3)
    x[0] = (b[0] * c0 + M[0, 1] * (M[1, 2] * b[2] - b[1] * M[2, 2]) + M[0, 2] * (b[1] * M[2, 1] - M[1, 1] * b[2])) / det
    x[1] = (M[0, 0] * (b[1] * M[2, 2] - M[1, 2] * b[2]) + b[0] * c1 + M[0, 2] * (M[1, 0] * b[2] - b[1] * M[2, 0])) / det
    x[2] = (M[0, 0] * (M[1, 1] * b[2] - b[1] * M[2, 1]) + M[0, 1] * (b[1] * M[2, 0] - M[1, 0] * b[2]) + b[0] * c2) / det
    return x


def corrected_targets_reference(u, v, x_scale, y_scale, powers, A, white, targets):
    """numpy reference of :func:`corrected_targets_kernel` (colorstation.lut.uniformity's maths)."""
    from colorstation.lut.uniformity import corrected_targets, luminance_gain

    x = (np.asarray(u) - x_scale[0]) / x_scale[1]
    y = (np.asarray(v) - y_scale[0]) / y_scale[1]
    V = np.stack([x**i * y**j for i, j in powers], axis=1)
    M = (V @ A.reshape(len(A), 9)).reshape(-1, 3, 3)
    return corrected_targets(M, targets), luminance_gain(M, white)
