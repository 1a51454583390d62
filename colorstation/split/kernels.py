"""Numba kernels of the split search (colorstation.split.search): the LUT and its secant, the QP.

Per point and independent, parallel over points. The tetrahedral
interpolation is colorstation.invert.interpolate's (the value of
colorstation.invert.forward without its temporaries, tested against it).
The vectorised search (``search.search_split_reference``) calls these
kernels once per linearisation; the fused kernel (``split.fused``) inlines
their per-point parts.
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.invert.compile_options import NO_REFCOUNTS
from colorstation.invert.interpolate import interpolate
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
LINEARISATIONS = 20
"""Linearisations at most; the secant iteration gains about a digit per step at first, less
where the split sits on a crease (the iteration then creeps along it)."""
SETTLED_RTOL = 1e-4
"""Settled when the split residual is below this × |T'|∞ (ΔE* ≈ 0.01). The final exact
inversion of the follower's value removes what is left, so only the choice of split, not
its accuracy, depends on this; neighbours settling a step apart differ by ~1e-4 in u."""
FOLLOWER_MARGIN = 0.02
"""Linear light the other projector is kept from its limits where the colour allows: its value
is recomputed at its own pixels, a pixel away, and must still fit its cube there (the split
moves by ~0.5 % of T' per pixel on a panel seen at 1.5 m from 1400 pixels)."""
CHORD_REACH = 0.01
"""A warm-started point's step reuses the chain's last secant (the chord method) while every coordinate
of both projectors is within this of where that secant was taken: a neighbour's split lies ~1e-3
away, and over 0.01 the secant of ±SECANT_STEP moves by a tenth of its width at most."""
CHORD_RATIO = 0.1
"""... and while the residual keeps falling by this factor a step (a chord step from a neighbour's split
gains two digits; where it gains less the secant is taken afresh)."""
MARGIN_RISE = 10.0
"""A warm-started margin pass ends, for the pass without the margin, at a step that raised the residual
by this factor with the follower on its margin: the margin has pushed it off its neighbour's split
at a limit, and the pass would only cycle until the stall test ends it."""
STALL_STEPS = 3
STALL_RATIO = 0.5
"""A point leaves the iteration when its residual has not halved over STALL_STEPS steps: a
feasible split converges at least that fast (from far away, through linearisations with no
split at all, the residual still falls by orders of magnitude), while a colour out of reach
cycles at a residual of several per cent."""


@numba.njit(cache=True, parallel=True)
def secant_kernel(n0, n1, n2, XYZ, u, F, J):
    """LUT(u) into F (n, 3) and its secant over ±SECANT_STEP into J (n, 3, 3), for u (n, 3)."""
    for n in numba.prange(u.shape[0]):
        u0, u1, u2 = u[n, 0], u[n, 1], u[n, 2]
        F[n, 0], F[n, 1], F[n, 2] = interpolate(n0, n1, n2, XYZ, u0, u1, u2)
        for c in range(3):
            hi = min(u[n, c] + SECANT_STEP, 1.0)
            lo = max(u[n, c] - SECANT_STEP, 0.0)
            up = interpolate(n0, n1, n2, XYZ, hi if c == 0 else u0, hi if c == 1 else u1, hi if c == 2 else u2)
            down = interpolate(n0, n1, n2, XYZ, lo if c == 0 else u0, lo if c == 1 else u1, lo if c == 2 else u2)
            for r in range(3):
                J[n, r, c] = (up[r] - down[r]) / (hi - lo)


@numba.njit(cache=True, parallel=True)
def interpolate_kernel(n0, n1, n2, XYZ, u, out):
    """LUT(u) into ``out`` (n, 3) for u (n, 3); node axes n0, n1, n2, XYZ (N_r, N_g, N_b, 3)."""
    for n in numba.prange(u.shape[0]):
        out[n, 0], out[n, 1], out[n, 2] = interpolate(n0, n1, n2, XYZ, u[n, 0], u[n, 1], u[n, 2])


def lut_forward(tlut, u) -> np.ndarray:
    """LUT(u) (n, 3) of a TetraLUT at finite node coordinates u (n, 3): invert.forward, in parallel."""
    out = np.empty((len(u), 3))
    interpolate_kernel(*tlut.nodes, tlut.XYZ, np.ascontiguousarray(u, dtype=np.float64), out)
    return out


@numba.njit(cache=True, **NO_REFCOUNTS)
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


@numba.njit(cache=True, **NO_REFCOUNTS)
def _residual(A, b, u, r):
    for i in range(3):
        r[i] = -b[i]
        for j in range(6):
            r[i] += A[i, j] * u[j]


@numba.njit(cache=True, **NO_REFCOUNTS)
def _separates(A, b, lo, hi, y):
    """True when min over the box of yᵀ(A u − b) > 0: a Farkas certificate that A u = b has no solution."""
    total = 0.0
    for j in range(6):
        a = A[0, j] * y[0] + A[1, j] * y[1] + A[2, j] * y[2]
        total += a * (lo[j] if a > 0 else hi[j])
    return total > y[0] * b[0] + y[1] * b[1] + y[2] * b[2]


@numba.njit(cache=True, inline="always")
def _abs_max(A):
    """max |A_ij| of A (3, 6) without a temporary."""
    m = 0.0
    for i in range(3):
        for j in range(6):
            m = max(m, abs(A[i, j]))
    return m


@numba.njit(cache=True, **NO_REFCOUNTS)
def project_one(A, b, lo, hi, u, scratch):
    """Projection of c onto {A u = b} ∩ [lo, hi] (A (3, 6), b (3,), lo, hi (6,)) into ``u`` (6,).

    Returns True when feasible. Newton on the concave dual φ: its gradient is
    2 (A u(μ) − b), its generalised Hessian −2 A_F A_Fᵀ over the free
    coordinates F (lo_j < u_j < hi_j), with Armijo backtracking. An
    infeasible problem has an unbounded dual, and as μ grows its direction
    becomes a Farkas certificate (:func:`_separates`): then it returns False
    at once. ``scratch`` holds the work arrays (:func:`qp_scratch`), reused
    from point to point by the fused kernel. Newton starts from the μ in
    ``scratch[0]`` (zeros for a cold start; a neighbouring problem's μ, which
    has the same active set, converges in a step) and leaves the solution's
    μ there, or zeros where infeasible. The solution is unique, so the start
    changes how many steps it takes, not the result.
    """
    mu, trial, step, v, r, H = scratch
    scale = max(abs(b[0]), abs(b[1]), abs(b[2])) + _abs_max(A)
    phi = _dual_value(A, b, lo, hi, mu, u)
    for _ in range(NEWTON_STEPS):
        _residual(A, b, u, r)
        if max(abs(r[0]), abs(r[1]), abs(r[2])) <= RESIDUAL_RTOL * scale:
            return True
        if _separates(A, b, lo, hi, mu):
            mu[:] = 0.0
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
        for i in range(3):
            mu[i] = trial[i]
        for j in range(6):
            u[j] = v[j]
        phi = value
    _residual(A, b, u, r)
    if max(abs(r[0]), abs(r[1]), abs(r[2])) <= RESIDUAL_RTOL * scale:
        return True
    mu[:] = 0.0
    return False


@numba.njit(cache=True, inline="always")
def qp_scratch():
    """The work arrays of :func:`project_one`: μ, trial μ, Newton step (3,) each, trial u (6,), residual (3,),
    dual Hessian (3, 3)."""
    return np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(6), np.zeros(3), np.zeros((3, 3))


@numba.njit(cache=True, parallel=True)
def project(A, b, lo, hi, u, ok, mu):
    """project_one for every row: A (n, 3, 6), b (n, 3), bounds lo, hi (6,); writes u (n, 6), ok (n,).

    mu (n, 3), in and out: each row's dual start (zeros: cold), then its solution's μ (zeros where infeasible).
    """
    for n in numba.prange(A.shape[0]):
        scratch = qp_scratch()
        scratch[0][:] = mu[n]
        ok[n] = project_one(A[n], b[n], lo, hi, u[n], scratch)
        mu[n] = scratch[0]
