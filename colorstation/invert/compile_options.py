"""numba options shared by the engine's compiled per-pixel (per-point, per-hit) functions.

A kernel that calls a compiled function of its own (not inlined) with arrays,
or tuples of arrays, once per pixel paid for numba's reference counting on
every call: the callee took and dropped a reference to each array it was
passed or unpacked, an atomic operation on a counter that all the kernel's
threads share, and each a barrier to LLVM's optimisation of the loop around
it. The nearest fallback's per-pixel functions, the split search's per-point
ones and the solve's per-pixel ones are compiled with :data:`NO_REFCOUNTS`.
"""

from __future__ import annotations

NO_REFCOUNTS = {"_nrt": False}
"""numba options of a compiled function that allocates nothing (numba refuses to compile one that would):
no reference counting. The caller's references keep the arrays alive for the call; results are the same to
the bit (tests/fallback/test_nearest_refcounts.py, tests/split/test_split_refcounts.py,
tests/solve/test_solve_refcounts.py)."""
FAST_ARITHMETIC = {"contract", "arcp", "nsz"}
"""numba ``fastmath`` flags of the nearest fallback's per-pixel functions: fused multiply-adds, division by
a reciprocal and no signed zeros, which leave NaN and ∞ as IEEE has them, so that the kernels' tests for
unusable pixels and NaN coordinates hold. Not ``reassoc`` (it folds x − x to 0, and an ∞ ambient passed as
usable) nor ``nnan``/``ninf``. Random pixels: 1.07× the throughput, the same share within 0.3 ΔE* of brute
force (docs/performance.md)."""
REORDERED_ARITHMETIC = FAST_ARITHMETIC | {"reassoc"}
""":data:`FAST_ARITHMETIC` and reassociation, for functions that take only values already tested finite
(the nearest fallback's Gauss-Newton, probes and candidates, below ``_nearest_block``'s test of a pixel):
reassociation may fold x − x to 0, so it must not reach a finiteness test. 1.01–1.02× more on random pixels."""
