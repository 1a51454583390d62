"""A cube root for CIE L*a*b*'s f(t) in the nearest kernels: no libm call, no division.

glibc's ``cbrt`` (with its ``frexp``, ``scalbn`` and exception checks) was
a fifth of the nearest kernel's time: a random pixel takes ~23 cube roots.
Here the inverse cube root y = t^(−1/3) starts from the bit pattern of t
(exponent divided by −3, ~3.4 % off) and two fourth-order steps on
e = 1 − t y³ (y ← y (1 + e/3 + 2e²/9 + 14e³/81), the series of
(1 − e)^(−1/3)) bring it to full double precision; then t^(1/3) = t y² and
d t^(1/3)/dt = y²/3 without a division. Relative error ≤ 1e-15 against
``np.cbrt`` for every normal t up to CBRT_LIMIT (tests/fallback/test_cbrt.py);
elsewhere (subnormal, huge, inf) ``np.cbrt`` answers. One compiled function,
not inlined by numba (LLVM still may): inlined at each of f(t)'s call sites it
added ~10 s of CPU to the kernel's first compilation, for no measurable speed.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

CBRT_MAGIC = 0x553EF0D844D01000
"""Bits of the start: y₀ = bits⁻¹(CBRT_MAGIC − bits(t) / 3) is t^(−1/3) within 3.4 % for every
normal t (the exponent's bias times 4/3, less the offset that minimises the largest error)."""
CBRT_FLOOR = 2.0**-1000
"""Smallest t of the inlined root (normal doubles with room for t·y³)."""
CBRT_LIMIT = 2.0**1000
"""Largest t of the inlined root; above it (and at inf) ``np.cbrt``."""


@intrinsic
def _bits(typingctx, x):
    """The IEEE 754 bit pattern of float64 x as an int64 (a bit cast, no conversion)."""

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _from_bits(typingctx, i):
    """The float64 whose bit pattern is int64 i."""

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


if nb.config.DISABLE_JIT:  # intrinsics do not run as Python: the same bit casts by numpy

    def _bits(x):
        return int(np.float64(x).view(np.int64))

    def _from_bits(i):
        return float(np.int64(i).view(np.float64))


@nb.njit(cache=True, error_model="numpy")
def cbrt_pair(t):
    """(t^(1/3), d t^(1/3)/dt) of a float64 t > 0, finite: ``cbrt_pair_numpy``'s values to ≤ 1e-15 relative."""
    if not (t >= CBRT_FLOOR and t <= CBRT_LIMIT):
        c = np.cbrt(t)
        return c, 1.0 / (3.0 * c * c)
    y = _from_bits(CBRT_MAGIC - _bits(t) // 3)
    for _ in range(2):
        e = 1.0 - t * (y * y * y)
        y = y + y * (e * (1.0 / 3.0 + e * (2.0 / 9.0 + e * (14.0 / 81.0))))
    y2 = y * y
    return t * y2, y2 * (1.0 / 3.0)


def cbrt_pair_numpy(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference of :func:`cbrt_pair`: t (...) > 0 -> (np.cbrt(t), 1 / (3 np.cbrt(t)²)), both (...)."""
    c = np.cbrt(np.asarray(t, dtype=np.float64))
    return c, 1.0 / (3.0 * c * c)
