"""Per-pixel falloff correction of the transported targets, numba and its numpy reference.

For each pixel q (full-resolution coordinates u, v): M_k(q) = Σ_t x^i y^j A[t]
(colorstation.lut.uniformity), the target in LUT_k space M_k(q)⁻¹ T (eq. 15
with the falloff) and the falloff's scalar part (the Y it gives the LUT's
white), one pass without (n, 3, 3) temporaries.
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.invert.compile_options import NO_REFCOUNTS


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
        # int64: prange's index is uint64 where it runs in parallel, int64 elsewhere (two compiles)
        _correct_one(np.int64(q), u, v, x_scale, y_scale, powers, A, white, targets, out, gain)
    return out, gain


@numba.njit(cache=True, **NO_REFCOUNTS)
def _correct_one(q, u, v, x_scale, y_scale, powers, A, white, targets, out, gain):
    """Pixel q of :func:`corrected_targets_kernel`, in scalars (no allocation per pixel, so no reference counts:
    each call took and dropped one on each of its ten arrays)."""
    x = (u[q] - x_scale[0]) / x_scale[1]
    y = (v[q] - y_scale[0]) / y_scale[1]
    m00 = m01 = m02 = m10 = m11 = m12 = m20 = m21 = m22 = 0.0
    for t in range(powers.shape[0]):
        w = 1.0
        for _ in range(powers[t, 0]):
            w *= x
        for _ in range(powers[t, 1]):
            w *= y
        m00 += w * A[t, 0, 0]
        m01 += w * A[t, 0, 1]
        m02 += w * A[t, 0, 2]
        m10 += w * A[t, 1, 0]
        m11 += w * A[t, 1, 1]
        m12 += w * A[t, 1, 2]
        m20 += w * A[t, 2, 0]
        m21 += w * A[t, 2, 1]
        m22 += w * A[t, 2, 2]
    b0, b1, b2 = targets[q, 0], targets[q, 1], targets[q, 2]
    # Cramer's rule: M is close to a multiple of the identity
    c0 = m11 * m22 - m12 * m21
    c1 = m12 * m20 - m10 * m22
    c2 = m10 * m21 - m11 * m20
    det = m00 * c0 + m01 * c1 + m02 * c2
    out[q, 0] = (b0 * c0 + m01 * (m12 * b2 - b1 * m22) + m02 * (b1 * m21 - m11 * b2)) / det
    out[q, 1] = (m00 * (b1 * m22 - m12 * b2) + b0 * c1 + m02 * (m10 * b2 - b1 * m20)) / det
    out[q, 2] = (m00 * (m11 * b2 - b1 * m21) + m01 * (b1 * m20 - m10 * b2) + b0 * c2) / det
    gain[q] = (m10 * white[0] + m11 * white[1] + m12 * white[2]) / white[1]


def corrected_targets_reference(u, v, x_scale, y_scale, powers, A, white, targets):
    """numpy reference of :func:`corrected_targets_kernel` (colorstation.lut.uniformity's maths)."""
    from colorstation.lut.uniformity import corrected_targets, luminance_gain

    x = (np.asarray(u) - x_scale[0]) / x_scale[1]
    y = (np.asarray(v) - y_scale[0]) / y_scale[1]
    V = np.stack([x**i * y**j for i, j in powers], axis=1)
    M = (V @ A.reshape(len(A), 9)).reshape(-1, 3, 3)
    return corrected_targets(M, targets), luminance_gain(M, white)
