"""Numba kernels of the split search (colorstation.split.search): the LUT and its secant, the QP.

Per point and independent, parallel over points. The tetrahedral
interpolation here gives the same value as colorstation.invert.forward (the
six-tetrahedra rule is continuous, so how ties between orderings are broken
does not matter) without its temporaries; it is tested against it.
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.invert.linalg import solve3

MID = 0.5
"""c: the preferred linear-light value of every channel (mid-light)."""
SECANT_STEP = 0.05
"""Half-width in u of the secant J_i: wider than the near-black cells of a 12³ grid, so it
bridges each crease, narrow enough to follow the white segment's curvature."""
NEWTON_STEPS = 60
"""Dual Newton steps at most per QP; a feasible one converges in under 10."""
RESIDUAL_RTOL = 1e-11
"""QP converged when |A u − b|∞ ≤ this × (|b|∞ + max |A|)."""


@numba.njit(cache=True, inline="always")
def _locate(axis, x):
    """Cell index and fractional coordinate of x on a strictly increasing node axis (clipped)."""
    n = axis.shape[0]
    x = min(max(x, axis[0]), axis[n - 1])
    lo, hi = 0, n - 2
    while lo < hi:  # last cell whose lower node is ≤ x
        mid = (lo + hi + 1) // 2
        if axis[mid] <= x:
            lo = mid
        else:
            hi = mid - 1
    return lo, (x - axis[lo]) / (axis[lo + 1] - axis[lo])


@numba.njit(cache=True, inline="always")
def _interpolate(n0, n1, n2, XYZ, u0, u1, u2):
    """Tetrahedral interpolation of the grid ``XYZ`` (N_r, N_g, N_b, 3) at (u0, u1, u2): (X, Y, Z).

    The same value as :func:`colorstation.invert.forward` (the six-tetrahedra
    rule is continuous, so how ties are broken does not matter), for the hot
    loop of :func:`split_search._linearise`. ``n0, n1, n2`` are the node axes.
    The path runs 000 → +e_a0 → +e_a0 + e_a1 → 111 in decreasing order of
    the fractional coordinates t, with weights 1 − t_a0, t_a0 − t_a1,
    t_a1 − t_a2, t_a2. Scalars only: an array allocated per call cost more
    than the interpolation.
    """
    i, t0 = _locate(n0, u0)
    j, t1 = _locate(n1, u1)
    k, t2 = _locate(n2, u2)
    a0, a1, a2 = 0, 1, 2  # sort the axes by t, largest first
    ta, tb, tc = t0, t1, t2
    if tb > ta:
        a0, a1, ta, tb = a1, a0, tb, ta
    if tc > tb:
        a1, a2, tb, tc = a2, a1, tc, tb
        if tb > ta:
            a0, a1, ta, tb = a1, a0, tb, ta
    i1, j1, k1 = i + (a0 == 0), j + (a0 == 1), k + (a0 == 2)  # the path's second vertex
    i2, j2, k2 = i1 + (a1 == 0), j1 + (a1 == 1), k1 + (a1 == 2)  # and its third
    w0, w1, w2 = 1.0 - ta, ta - tb, tb - tc
    x = w0 * XYZ[i, j, k, 0] + w1 * XYZ[i1, j1, k1, 0] + w2 * XYZ[i2, j2, k2, 0] + tc * XYZ[i + 1, j + 1, k + 1, 0]
    y = w0 * XYZ[i, j, k, 1] + w1 * XYZ[i1, j1, k1, 1] + w2 * XYZ[i2, j2, k2, 1] + tc * XYZ[i + 1, j + 1, k + 1, 1]
    z = w0 * XYZ[i, j, k, 2] + w1 * XYZ[i1, j1, k1, 2] + w2 * XYZ[i2, j2, k2, 2] + tc * XYZ[i + 1, j + 1, k + 1, 2]
    return x, y, z


@numba.njit(cache=True, parallel=True)
def secant_kernel(n0, n1, n2, XYZ, u, F, J):
    """LUT(u) into F (n, 3) and its secant over ±SECANT_STEP into J (n, 3, 3), for u (n, 3)."""
    for n in numba.prange(u.shape[0]):
        u0, u1, u2 = u[n, 0], u[n, 1], u[n, 2]
        F[n, 0], F[n, 1], F[n, 2] = _interpolate(n0, n1, n2, XYZ, u0, u1, u2)
        for c in range(3):
            hi = min(u[n, c] + SECANT_STEP, 1.0)
            lo = max(u[n, c] - SECANT_STEP, 0.0)
            up = _interpolate(n0, n1, n2, XYZ, hi if c == 0 else u0, hi if c == 1 else u1, hi if c == 2 else u2)
            down = _interpolate(n0, n1, n2, XYZ, lo if c == 0 else u0, lo if c == 1 else u1, lo if c == 2 else u2)
            for r in range(3):
                J[n, r, c] = (up[r] - down[r]) / (hi - lo)


@numba.njit(cache=True, parallel=True)
def interpolate_kernel(n0, n1, n2, XYZ, u, out):
    """LUT(u) into ``out`` (n, 3) for u (n, 3); node axes n0, n1, n2, XYZ (N_r, N_g, N_b, 3)."""
    for n in numba.prange(u.shape[0]):
        out[n, 0], out[n, 1], out[n, 2] = _interpolate(n0, n1, n2, XYZ, u[n, 0], u[n, 1], u[n, 2])


def lut_forward(tlut, u) -> np.ndarray:
    """LUT(u) (n, 3) of a TetraLUT at finite node coordinates u (n, 3): invert.forward, in parallel."""
    out = np.empty((len(u), 3))
    interpolate_kernel(*tlut.nodes, tlut.XYZ, np.ascontiguousarray(u, dtype=np.float64), out)
    return out


@numba.njit(cache=True)
def _dual_value(A, b, lo, hi, mu, u):
    """u(μ) = clip(c − Aᵀμ, lo, hi) into ``u``; returns the dual φ(μ) = ‖u − c‖² + 2 μ·(A u − b)."""
    phi = 0.0
    for j in range(6):
        v = MID - (A[0, j] * mu[0] + A[1, j] * mu[1] + A[2, j] * mu[2])
        u[j] = min(max(v, lo[j]), hi[j])
        phi += (u[j] - MID) ** 2
    for i in range(3):
        r = -b[i]
        for j in range(6):
            r += A[i, j] * u[j]
        phi += 2.0 * mu[i] * r
    return phi


@numba.njit(cache=True)
def _residual(A, b, u, r):
    for i in range(3):
        r[i] = -b[i]
        for j in range(6):
            r[i] += A[i, j] * u[j]


@numba.njit(cache=True)
def _separates(A, b, lo, hi, y):
    """True when min over the box of yᵀ(A u − b) > 0: a Farkas certificate that A u = b has no solution."""
    total = 0.0
    for j in range(6):
        a = A[0, j] * y[0] + A[1, j] * y[1] + A[2, j] * y[2]
        total += a * (lo[j] if a > 0 else hi[j])
    return total > y[0] * b[0] + y[1] * b[1] + y[2] * b[2]


@numba.njit(cache=True)
def _project_one(A, b, lo, hi, u):
    """Projection of c onto {A u = b} ∩ [lo, hi] (A (3, 6), b (3,), lo, hi (6,)) into ``u``.

    Returns True when feasible. Newton on the concave dual φ: its gradient is
    2 (A u(μ) − b), its generalised Hessian −2 A_F A_Fᵀ over the free
    coordinates F (lo_j < u_j < hi_j), with Armijo backtracking. An
    infeasible problem has an unbounded dual, and as μ grows its direction
    becomes a Farkas certificate (:func:`_separates`): then it returns False
    at once.
    """
    mu = np.zeros(3)
    trial = np.zeros(3)
    step = np.zeros(3)
    v = np.zeros(6)
    r = np.zeros(3)
    H = np.zeros((3, 3))
    scale = np.abs(b).max() + np.abs(A).max()
    phi = _dual_value(A, b, lo, hi, mu, u)
    for _ in range(NEWTON_STEPS):
        _residual(A, b, u, r)
        if max(abs(r[0]), abs(r[1]), abs(r[2])) <= RESIDUAL_RTOL * scale:
            return True
        if _separates(A, b, lo, hi, mu):
            return False
        H[:] = 0.0
        for j in range(6):
            if lo[j] < u[j] < hi[j]:
                for i in range(3):
                    for k in range(3):
                        H[i, k] += A[i, j] * A[k, j]
        for i in range(3):
            H[i, i] += 1e-12 * scale * scale  # no free coordinate: a gradient step
        step[0], step[1], step[2] = solve3(H, r)
        slope = 2.0 * (r[0] * step[0] + r[1] * step[1] + r[2] * step[2])
        t = 1.0
        value = phi
        for _ in range(40):
            for i in range(3):
                trial[i] = mu[i] + t * step[i]
            value = _dual_value(A, b, lo, hi, trial, v)
            if value >= phi + 1e-4 * t * slope:
                break
            t *= 0.5
        mu[:] = trial
        u[:] = v
        phi = value
    _residual(A, b, u, r)
    return max(abs(r[0]), abs(r[1]), abs(r[2])) <= RESIDUAL_RTOL * scale


@numba.njit(cache=True, parallel=True)
def project(A, b, lo, hi, u, ok):
    """_project_one for every row: A (n, 3, 6), b (n, 3), bounds lo, hi (6,); writes u (n, 6), ok (n,)."""
    for n in numba.prange(A.shape[0]):
        ok[n] = _project_one(A[n], b[n], lo, hi, u[n])
