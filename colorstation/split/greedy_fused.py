"""The greedy split (eq. 19–23) fused into one numba kernel: each point's whole greedy split in one pass.

Does per point what :func:`colorstation.split.greedy.greedy_split_reference`
does over arrays: eq. 20–21 (projector 1 alone), else step 4's bisection
along the capped hue line from projector 1's black (the steps and rule of
``fallback.dispatch.fallback_clip``: CLIP_STEPS halvings of t ∈ [0, 1],
keeping the last in-gamut point), then eq. 22–23's exact fill of projector 2.
The array path runs CLIP_STEPS separate inversions over fancy-indexed arrays
for step 4; here a point's bisection stays in registers. LUTs and inversion
indexes are passed and tupled as in :mod:`colorstation.split.fused`.
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.fallback.dispatch import CLIP_STEPS
from colorstation.invert import TetraLUT, forward
from colorstation.invert.tolerances import TOL
from colorstation.split.fused import CHUNK, _fill_point, _invert_point, kernel_arrays
from colorstation.split.kernels import NO_REFCOUNTS


@numba.njit(cache=True, error_model="numpy")
def _cap(T, g, B_1, B_2):
    """Step 4's cap t_max ∈ [0, 1] of the segment B_1 → T'/g_1 at one point: T' − g_1 X_1 − g_2 B_2 ≥ 0.

    T (3,) T', g (2,), B_1, B_2 (3,) the blacks; NaN where a component's
    ratio is NaN, as the array path's ``min`` gives it.
    """
    limit = np.inf
    for c in range(3):
        rise = T[c] - g[0] * B_1[c]  # g_1 (T'/g_1 − B_1)
        room = (T[c] - g[1] * B_2[c]) - g[0] * B_1[c]  # T' − g_1 B_1 − g_2 B_2 (eq. 20's T'' − g_1 B_1)
        if rise > 0:
            q = room / rise
            if q != q:
                return np.nan
            limit = min(limit, q)
    return min(max(limit, 0.0), 1.0)


@numba.njit(cache=True, error_model="numpy", **NO_REFCOUNTS)
def _greedy_chunk(T, g, B_1, B_2, steps, eps, shortcut, u, solved, luts, invs, x, d, start, stop):
    """Points start…stop − 1 of :func:`greedy_kernel` (its arguments, the LUTs and indexes tupled), x (6,) and
    d (3,) the chunk's work arrays. Without numba's reference counting (it allocates nothing; the kernel keeps
    the arrays alive), as the search's per-point functions (``kernels.NO_REFCOUNTS``)."""
    for p in range(start, stop):
        Tp, gp = T[p], g[p]
        for j in range(6):
            x[j] = 0.0
        # eq. 20–21: T'' = T' − g_2 B_2, inverted through projector 1 alone
        found, c0, c1, c2 = _invert_point(
            invs[0],
            eps,
            shortcut,
            (Tp[0] - gp[1] * B_2[0]) / gp[0],
            (Tp[1] - gp[1] * B_2[1]) / gp[0],
            (Tp[2] - gp[1] * B_2[2]) / gp[0],
        )
        if found:
            x[0], x[1], x[2] = c0, c1, c2
            ok = True
        else:
            # step 4: bisection on B_1 + t d, d = (B_1 + t_max · rise / g_1) − B_1, as fallback_clip
            t_max = _cap(Tp, gp, B_1, B_2)
            for c in range(3):
                d[c] = (B_1[c] + t_max * (Tp[c] - gp[0] * B_1[c]) / gp[0]) - B_1[c]
            lo, hi = 0.0, 1.0
            for _ in range(steps):
                mid = (lo + hi) / 2
                found, c0, c1, c2 = _invert_point(
                    invs[0], eps, shortcut, B_1[0] + mid * d[0], B_1[1] + mid * d[1], B_1[2] + mid * d[2]
                )
                if found:
                    lo = mid
                    x[0], x[1], x[2] = c0, c1, c2
                else:
                    hi = mid
            ok = _fill_point(luts, invs, eps, shortcut, Tp, gp, x, 1)  # eq. 22–23; unsolved: x[3:] stays black
        for j in range(3):
            u[p, 0, j], u[p, 1, j] = x[j], x[3 + j]
        solved[p] = ok


@numba.njit(cache=True, parallel=True, error_model="numpy")
def greedy_kernel(
    T,  # (n, 3) T' = XYZ_des − XYZ_amb, cd/m² (eq. 19)
    g,  # (n, 2) form factors g_1, g_2 (eq. 4–5, 17)
    B_1,  # (3,) projector 1's black LUT_1k(0), LUT units
    B_2,  # (3,) projector 2's black LUT_2k(0), LUT units
    steps,  # CLIP_STEPS: halvings of the step-4 bisection
    eps,  # TOL.inside_float64 of the exact inversion
    shortcut,  # TOL.shortcut of the exact inversion
    u,  # (n, 2, 3) out: linear-light values; unsolved: projector 1's step-4 colour, projector 2 black
    solved,  # (n,) bool out
    a0, a1, a2, XYZ_0,  # projector 1: node axes and grid (N_r, N_g, N_b, 3)
    b0, b1, b2, XYZ_1,  # projector 2: the same
    p0, e0, P0, o0, l0, f0, m0, s0, st0, t0, bd0,  # projector 1's inversion index (numba_backend.kernel_index)
    p1, e1, P1, o1, l1, f1, m1, s1, st1, t1, bd1,  # projector 2's
):  # fmt: skip
    """greedy_split_reference per point, in parallel over chunks of CHUNK points."""
    n = T.shape[0]
    for chunk in numba.prange((n + CHUNK - 1) // CHUNK):
        luts = ((a0, a1, a2, XYZ_0), (b0, b1, b2, XYZ_1))
        invs = ((p0, e0, P0, o0, l0, f0, m0, s0, st0, t0, bd0), (p1, e1, P1, o1, l1, f1, m1, s1, st1, t1, bd1))
        x, d, start = np.zeros(6), np.empty(3), chunk * CHUNK
        _greedy_chunk(T, g, B_1, B_2, steps, eps, shortcut, u, solved, luts, invs, x, d, start, min(n, start + CHUNK))


def greedy_points(tetra: tuple[TetraLUT, TetraLUT], T: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`greedy_kernel` on TetraLUTs: T (n, 3), g (n, 2) → u (n, 2, 3), solved (n,) bool.

    One call; a caller that must stop between blocks splits T (the points
    are independent: split.points.BLOCK).
    """
    n = len(T)
    u, solved = np.zeros((n, 2, 3)), np.zeros(n, dtype=bool)
    if n == 0:
        return u, solved
    T, g = (np.ascontiguousarray(a, dtype=np.float64) for a in (T, g))
    B_1, B_2 = (np.ascontiguousarray(forward(t, np.zeros((1, 3)))[0]) for t in tetra)
    greedy_kernel(
        T, g, B_1, B_2, CLIP_STEPS, TOL.inside_float64, TOL.shortcut, u, solved, *kernel_arrays(tetra)
    )  # fmt: skip
    return u, solved
