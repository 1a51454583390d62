"""The split search fused into one numba kernel: every point's whole search in one call.

Does per point what :func:`colorstation.split.search.search_split_reference`
does over arrays (module docstring of ``split.search``): sequential
linearisation from mid-light with the secant J_i, the QP projection (with
the follower's margin, then without), the stall test, the exact fill of the
follower's value once settled (eq. 22–23), and at the end the completion of
``complete_split``. The vectorised path makes ~20 numpy ↔ numba round trips
over fancy-indexed arrays per linearisation; here a point's state stays in
registers and a few per-thread work arrays, allocated once per chunk of
points, never in the loop.

Inside, a LUT is ``lut = (n0, n1, n2, XYZ)`` (node axes (N_r,), (N_g,),
(N_b,), grid (N_r, N_g, N_b, 3)) and an inversion index
``invert.numba_backend.kernel_index``'s tuple; ``luts`` and ``invs`` hold
the leader's and the follower's.
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.invert import Backend, TetraLUT, get_backend
from colorstation.invert.interpolate import interpolate
from colorstation.invert.linalg import solve3
from colorstation.invert.numba_backend import kernel_index, scan_bin, tetra_coords
from colorstation.invert.tolerances import TOL
from colorstation.split.kernels import (
    CHORD_RATIO,
    CHORD_REACH,
    FOLLOWER_MARGIN,
    LINEARISATIONS,
    MARGIN_RISE,
    MID,
    NO_REFCOUNTS,
    SECANT_STEP,
    SETTLED_RTOL,
    STALL_RATIO,
    project_one,
    qp_scratch,
)

CHUNK = 64
"""Points per parallel work unit of the fill: each allocates its work arrays once."""
CHAIN = 64
"""Points per chain of the search (its parallel work unit, :func:`search_kernel`): the first starts from
mid-light, each other from its predecessor's split."""
WARM_RTOL = 0.05
"""A point starts from its predecessor's split where their T' and g differ by at most this (relative):
neighbouring pixels on one surface (the colour moves by ~0.5 % of T' a pixel); a row's end, a
material's edge or a jump in the target start from mid-light."""
FILL_BLOCK = 1 << 16
"""Points of a fill between two cancellation checks: a fill costs well under a microsecond a
point, so a block takes a few tens of milliseconds on two loaded cores."""


@numba.njit(cache=True, inline="always")
def _light(lut, x, off):
    """LUT(x[off:off+3]) as a 3-tuple (eq. 8, 10)."""
    n0, n1, n2, XYZ = lut
    return interpolate(n0, n1, n2, XYZ, x[off], x[off + 1], x[off + 2])


@numba.njit(cache=True, inline="always")
def _secant_columns(lut, x, off, J):
    """Writes the secant of LUT at x[off:off+3] over ±SECANT_STEP (one-sided at the cube's faces) into
    J[:, off:off+3]."""
    n0, n1, n2, XYZ = lut
    u0, u1, u2 = x[off], x[off + 1], x[off + 2]
    for c in range(3):
        hi = min(x[off + c] + SECANT_STEP, 1.0)
        lo = max(x[off + c] - SECANT_STEP, 0.0)
        up = interpolate(n0, n1, n2, XYZ, hi if c == 0 else u0, hi if c == 1 else u1, hi if c == 2 else u2)
        down = interpolate(n0, n1, n2, XYZ, lo if c == 0 else u0, lo if c == 1 else u1, lo if c == 2 else u2)
        for r in range(3):
            J[r, off + c] = (up[r] - down[r]) / (hi - lo)


@numba.njit(cache=True, inline="always")
def _invert_point(inv, eps, shortcut, y0, y1, y2):
    """Exact inversion of one target (eq. 7–10): (found, c0, c1, c2), the rule of invert.invert."""
    if not (abs(y0) < np.inf and abs(y1) < np.inf and abs(y2) < np.inf):  # False for NaN too
        return False, 0.0, 0.0, 0.0
    t, a, b, g = scan_bin(inv[:10], eps, shortcut, y0, y1, y2)
    if t < 0:
        return False, 0.0, 0.0, 0.0
    c = tetra_coords(inv[0], inv[10], t, a, b, g)
    return True, c[0], c[1], c[2]


@numba.njit(cache=True, error_model="numpy", **NO_REFCOUNTS)
def _fill_point(luts, invs, eps, shortcut, T, g, x, own):
    """eq. 22–23 at one point: projector ``own``'s value completing the other's x[3·other:] exactly.

    Writes it into x[3·own:] and returns True where the remainder is in
    ``own``'s gamut; leaves x alone otherwise.
    """
    other = 1 - own
    n0, n1, n2, XYZ = luts[other]
    F = interpolate(n0, n1, n2, XYZ, x[3 * other], x[3 * other + 1], x[3 * other + 2])
    y0 = (T[0] - g[other] * F[0]) / g[own]
    y1 = (T[1] - g[other] * F[1]) / g[own]
    y2 = (T[2] - g[other] * F[2]) / g[own]
    found, c0, c1, c2 = _invert_point(invs[own], eps, shortcut, y0, y1, y2)
    if found:
        x[3 * own], x[3 * own + 1], x[3 * own + 2] = c0, c1, c2
    return found


@numba.njit(cache=True, inline="always")
def _within(x, at, reach):
    """True when every coordinate of x (6,) is within ``reach`` of at (6,)."""
    for j in range(6):
        if abs(x[j] - at[j]) > reach:
            return False
    return True


@numba.njit(cache=True, inline="always")
def _on_margin(x, other, margin):
    """True when a coordinate of the other projector's x[3·other:] is on or beyond its margin."""
    for j in range(3 * other, 3 * other + 3):
        if x[j] <= margin or x[j] >= 1.0 - margin:
            return True
    return False


@numba.njit(cache=True, inline="always")
def _settled_multipliers(J, g, x, lo, hi, r0, r1, r2):
    """Δμ (3-tuple) = −(A_F A_Fᵀ)⁻¹ r: the step that takes the last QP's multipliers to the split that meets
    the equation under the secant J (3, 6) from x (6,), A = g J, F the coordinates strictly inside [lo, hi],
    r the residual at x (eq. 19 less both lights); (0, 0, 0) with fewer than three free coordinates."""
    h00 = h01 = h02 = h11 = h12 = h22 = 0.0
    free = 0
    for j in range(6):
        if lo[j] < x[j] < hi[j]:
            a = g[0 if j < 3 else 1]
            a0, a1, a2 = a * J[0, j], a * J[1, j], a * J[2, j]
            h00 += a0 * a0
            h01 += a0 * a1
            h02 += a0 * a2
            h11 += a1 * a1
            h12 += a1 * a2
            h22 += a2 * a2
            free += 1
    if free < 3:
        return 0.0, 0.0, 0.0
    d0, d1, d2 = solve3(((h00, h01, h02), (h01, h11, h12), (h02, h12, h22)), (r0, r1, r2))
    return -d0, -d1, -d2


@numba.njit(cache=True, error_model="numpy", **NO_REFCOUNTS)
def _iterate_point(luts, invs, eps, shortcut, T, g, keep, margin, warm, chord, refine, work, scratch):
    """The sequential linearisation of one point from x (6,), as search._iterate.

    ``work`` is the chain's work arrays (:func:`search_kernel`): x (6,) the
    point's split, in and out, then x0, v (6,), A (3, 6), b (3,), J (3, 6),
    at, lo, hi, whole_lo, whole_hi (6,).

    With ``warm`` each QP starts from the last one's μ (``scratch[0]``),
    otherwise from zeros. J (3, 6) holds the last secant of both LUTs and
    at (6,) where it was taken (inf: none yet); with ``chord`` a step
    reuses it where x is within CHORD_REACH of ``at`` and the last step cut
    the residual by CHORD_RATIO, and a margin pass ends where the margin
    binds (:func:`_on_margin`) and the last step raised the residual
    MARGIN_RISE-fold. With ``refine`` a point settling in the margin pass
    leaves the multipliers of its exact split under J in ``scratch[0]``
    (:func:`_settled_multipliers`), which the next points' predicted starts
    extrapolate.

    Returns (settled, steps, secants, rose): True when settled and exact,
    the LUT evaluations it took (each but a settled or stalled last one
    followed by a QP projection), the secants it took afresh, and True where
    the residual it stopped at is above the one it started from.
    """
    x, _, v, A, b, J, at, lo, hi, whole_lo, whole_hi = work
    other = 1 - keep
    for j in range(6):
        lo[j], hi[j] = 0.0, 1.0
    for j in range(3):
        lo[3 * other + j], hi[3 * other + j] = margin, 1.0 - margin
    scale = max(abs(T[0]), abs(T[1]), abs(T[2]))
    h0 = h1 = h2 = np.inf  # relative residuals of the last STALL_STEPS steps
    secants = 0
    first = np.inf
    for step in range(LINEARISATIONS):
        F0 = _light(luts[0], x, 0)
        F1 = _light(luts[1], x, 3)
        r0 = T[0] - g[0] * F0[0] - g[1] * F1[0]
        r1 = T[1] - g[0] * F0[1] - g[1] * F1[1]
        r2 = T[2] - g[0] * F0[2] - g[1] * F1[2]
        relative = max(abs(r0), abs(r1), abs(r2)) / scale
        stalled = relative > STALL_RATIO * h0
        diverged = relative > MARGIN_RISE * h2
        fell = relative <= CHORD_RATIO * h2
        h0, h1, h2 = h1, h2, relative
        if step == 0:
            first = relative
        # close enough: the other's value by exact inversion; where that is just outside its
        # gamut (it sits at a limit) the iteration goes on, so the remainder comes ever closer
        if relative <= SETTLED_RTOL:
            d0 = d1 = d2 = 0.0
            if refine and margin > 0.0:  # x is still the QP's point here: the fill moves the other's value
                d0, d1, d2 = _settled_multipliers(J, g, x, lo, hi, r0, r1, r2)
            if _fill_point(luts, invs, eps, shortcut, T, g, x, other):
                mu = scratch[0]
                mu[0], mu[1], mu[2] = mu[0] + d0, mu[1] + d1, mu[2] + d2
                return True, step + 1, secants, False
        if stalled:
            return False, step + 1, secants, relative > first
        # a warm start whose follower sat beyond the margin jumps when the margin pushes it back in
        # (near black its LUT creases): the pass without it takes over at once rather than after
        # STALL_STEPS steps of cycling between infeasible linearisations
        if chord and margin > 0.0 and diverged and _on_margin(x, other, margin):
            return False, step + 1, secants, relative > first
        # the secant only where the point goes on (a settled point's last step is two LUT values),
        # and with ``chord`` only where the chain's last one is too far or no longer converges
        if not (chord and fell and _within(x, at, CHORD_REACH)):
            _secant_columns(luts[0], x, 0, J)
            _secant_columns(luts[1], x, 3, J)
            for j in range(6):
                at[j] = x[j]
            secants += 1
        for i in range(3):
            s = 0.0
            for j in range(6):
                A[i, j] = g[0 if j < 3 else 1] * J[i, j]
                s += A[i, j] * x[j]
            b[i] = (r0 if i == 0 else (r1 if i == 1 else r2)) + s
        # where even the whole cube has no solution, the diverged dual's clipped point: a corner
        # of the cube in the direction the colour lies, from which the next linearisation starts
        if not warm:
            scratch[0][:] = 0.0
        if not project_one(A, b, lo, hi, v, scratch):
            project_one(A, b, whole_lo, whole_hi, v, scratch)
        for j in range(6):
            x[j] = v[j]
    return False, LINEARISATIONS, secants, False


@numba.njit(cache=True, inline="always")
def predicted_start(J, g, mu_1, mu_2, keep, v):
    """The start predicted from the chain's last two points' QP multipliers μ_1, μ_2 (3,) each: with
    μ = 2 μ_1 − μ_2 (linear extrapolation along the chain), v (6,) = clip(c − Aᵀμ) over the cube with the
    follower's margin, A = g J (J (3, 6) the chain's last secant of both LUTs, g (2,) this point's form
    factors). v is the projection of mid-light onto the linearised family through v itself (the dual's
    point, :func:`kernels.project_one`), so where its residual already meets the settle test it is the
    split a QP step would have settled at, within that test. Returns μ (3-tuple)."""
    e0, e1, e2 = 2.0 * mu_1[0] - mu_2[0], 2.0 * mu_1[1] - mu_2[1], 2.0 * mu_1[2] - mu_2[2]
    for j in range(6):
        a = g[0 if j < 3 else 1]
        w = MID - ((a * J[0, j]) * e0 + (a * J[1, j]) * e1 + (a * J[2, j]) * e2)
        margin = FOLLOWER_MARGIN if j // 3 != keep else 0.0
        v[j] = min(max(w, margin), 1.0 - margin)
    return e0, e1, e2


@numba.njit(cache=True, inline="always")
def warm_from(T, g, p, q):
    """True when point q's split may start point p's search: T' and both g within WARM_RTOL of p's (eq. 19)."""
    scale = max(abs(T[p, 0]), abs(T[p, 1]), abs(T[p, 2]))
    for c in range(3):
        if abs(T[p, c] - T[q, c]) > WARM_RTOL * scale:
            return False
    for i in range(2):
        if abs(g[p, i] - g[q, i]) > WARM_RTOL * g[p, i]:
            return False
    return True


@numba.njit(cache=True, error_model="numpy", **NO_REFCOUNTS)
def _search_chain(
    T, g, start, stop, keep, warm, chord, predict, eps, shortcut, u, solved, steps, secants, luts, invs, work,
    scratch, mu_1, mu_2,
):  # fmt: skip
    """One chain of :func:`search_kernel`: points start…stop − 1 of T (n, 3) and g (n, 2), their results into u,
    solved, steps and secants (the kernel's arguments). ``work`` and ``scratch`` are the chain's work arrays
    (:func:`_iterate_point`, :func:`kernels.qp_scratch`), mu_1, mu_2 (3,) the last two points' QP multipliers.
    Without numba's reference counting (it allocates nothing): the kernel allocates once a chain and keeps
    every array alive."""
    lean = chord and warm
    run = 0  # consecutive points up to the last, each warm from its predecessor, settled with the margin
    x, x0, J, at = work[0], work[1], work[5], work[6]
    for p in range(start, stop):
        Tp, gp = T[p], g[p]
        # x still holds the predecessor's split
        started = warm and p > start and solved[p - 1] and warm_from(T, g, p, p - 1)
        if not started:
            x[:] = MID
            scratch[0][:] = 0.0
        rules = lean and started  # a cold start searches as it always did
        if predict and rules and run >= 2:
            v = work[2]  # the QP's output, free until the point's first QP
            e = predicted_start(J, gp, mu_1, mu_2, keep, v)
            if _within(v, at, CHORD_REACH):  # the chain's secant is still a fair one there
                for j in range(6):
                    x[j] = v[j]
                scratch[0][0], scratch[0][1], scratch[0][2] = e
        refine = predict and lean
        ok, margin, count, fresh = False, False, 0, 0
        # the warm start's search, then where it does not settle the cold search, as if there were no
        # predecessor; each in both passes (:func:`_iterate_point`): with the follower's margin, then
        # without from where the first stopped (with chord rules: from where it started, where its
        # residual was lower there). One call site, so one compiled build of the point's function.
        for attempt in range(2 if started else 1):
            if attempt == 1:
                x[:] = MID
                scratch[0][:] = 0.0
            chord_rules = rules and attempt == 0
            for j in range(6):
                x0[j] = x[j]
            for pass_margin in (FOLLOWER_MARGIN, 0.0):
                settled, n_steps, n_secants, rose = _iterate_point(
                    luts, invs, eps, shortcut, Tp, gp, keep, pass_margin, warm, chord_rules, refine, work, scratch
                )
                count += n_steps
                fresh += n_secants
                if settled:
                    ok, margin = True, pass_margin > 0.0
                    break
                if chord_rules and rose:
                    for j in range(6):
                        x[j] = x0[j]
            if ok:
                break
        run = (run + 1 if started else 1) if margin else 0
        for i in range(3):
            mu_2[i], mu_1[i] = mu_1[i], scratch[0][i]
        if not ok:  # complete_split: the other's value recomputed, else keep's
            ok = _fill_point(luts, invs, eps, shortcut, Tp, gp, x, 1 - keep)
            if not ok:
                ok = _fill_point(luts, invs, eps, shortcut, Tp, gp, x, keep)
        for j in range(3):
            u[p, 0, j], u[p, 1, j] = x[j], x[3 + j]
        solved[p] = ok
        steps[p] = count
        secants[p] = fresh


@numba.njit(cache=True, parallel=True, error_model="numpy")
def search_kernel(
    T,  # (n, 3) T' = XYZ_des − XYZ_amb, cd/m² (eq. 19)
    g,  # (n, 2) form factors g_1, g_2 (eq. 4–5, 17)
    keep,  # 0 or 1: the projector whose searched value is kept (the other's is recomputed exactly)
    warm,  # True: a point starts from its predecessor's split (WARM_RTOL); False: every point from mid-light
    chord,  # True (with warm): the chain's last secant reused while near and converging, the margin left early
    predict,  # True (with chord): a point after two settled in the margin pass starts from predicted_start
    eps,  # TOL.inside_float64 of the exact inversion
    shortcut,  # TOL.shortcut of the exact inversion
    u,  # (n, 2, 3) out: linear-light values of both projectors
    solved,  # (n,) bool out: u makes T' exactly (to the LUTs)
    steps,  # (n,) int64 out: LUT evaluations of the point's search (_iterate_point's steps, all passes)
    secants,  # (n,) int64 out: secants of both LUTs the point's search took afresh (12 LUT values each)
    a0, a1, a2, XYZ_0,  # leader: node axes and grid (N_r, N_g, N_b, 3)
    b0, b1, b2, XYZ_1,  # follower: the same
    p0, e0, P0, o0, l0, f0, m0, s0, st0, t0, bd0,  # leader's inversion index (numba_backend.kernel_index)
    p1, e1, P1, o1, l1, f1, m1, s1, st1, t1, bd1,  # follower's
):  # fmt: skip
    """The mid-light exact split of every target (search_split_reference's result), in parallel over chains.

    A chain is CHAIN consecutive points (neighbouring pixels in image order):
    its first starts from mid-light, every other, with ``warm``, from its
    predecessor's split and QP multipliers where :func:`warm_from` allows,
    and from mid-light again where that start does not settle; with ``chord``
    (and ``warm``) the chain's last secant carries over from point to point
    (J and where it was taken, ``at``); with ``predict`` (and ``chord``) a
    point after two that settled with the margin starts from
    :func:`predicted_start` where that lies within CHORD_REACH of ``at``,
    and settles at its first evaluation where that start meets the settle
    test (docs/split.md, "Predicted starts"). A parallel kernel takes no tuples of
    arrays, so the LUTs and indexes come one array each (:func:`search_points`
    passes them) and are tupled per chain.
    """
    n = T.shape[0]
    for chain in numba.prange((n + CHAIN - 1) // CHAIN):
        luts = ((a0, a1, a2, XYZ_0), (b0, b1, b2, XYZ_1))
        invs = ((p0, e0, P0, o0, l0, f0, m0, s0, st0, t0, bd0), (p1, e1, P1, o1, l1, f1, m1, s1, st1, t1, bd1))
        x, x0, v, A, b, J = np.empty(6), np.empty(6), np.empty(6), np.empty((3, 6)), np.empty(3), np.empty((3, 6))
        at = np.full(6, np.inf)  # where J was taken: none yet
        work = (x, x0, v, A, b, J, at, np.empty(6), np.empty(6), np.zeros(6), np.ones(6))
        scratch = qp_scratch()
        mu_1, mu_2 = np.zeros(3), np.zeros(3)  # the QP multipliers the last and the one before ended with
        start = chain * CHAIN
        _search_chain(
            T, g, start, min(n, start + CHAIN), keep, warm, chord, predict, eps, shortcut, u, solved, steps, secants,
            luts, invs, work, scratch, mu_1, mu_2,
        )  # fmt: skip


def search_points(
    tetra: tuple[TetraLUT, TetraLUT],
    T: np.ndarray,
    g: np.ndarray,
    keep: int = 0,
    warm: bool = True,
    chord: bool = True,
    predict: bool = True,
):
    """:func:`search_kernel` on TetraLUTs: T (n, 3), g (n, 2) → u (n, 2, 3), solved (n,) bool, and per point the
    LUT evaluations and the secants taken, (n,) int each."""
    n = T.shape[0]
    u, solved = np.empty((n, 2, 3)), np.zeros(n, dtype=bool)
    steps, secants = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    T, g = (np.ascontiguousarray(a, dtype=np.float64) for a in (T, g))
    search_kernel(
        T,
        g,
        keep,
        warm,
        chord,
        predict,
        TOL.inside_float64,
        TOL.shortcut,
        u,
        solved,
        steps,
        secants,
        *kernel_arrays(tetra),
    )
    return u, solved, steps, secants


def _readonly(a: np.ndarray) -> np.ndarray:
    """A read-only C-contiguous view: both projectors' tuples then have one numba type (one compiled kernel)."""
    view = np.ascontiguousarray(a).view()
    view.flags.writeable = False
    return view


@numba.njit(cache=True, parallel=True, error_model="numpy")
def fill_kernel(
    T,  # (n, 3) T' = XYZ_des − XYZ_amb, cd/m² (eq. 19)
    g,  # (n, 2) form factors g_1, g_2
    u_other,  # (n, 3) the other projector's given linear-light values
    own,  # 0 or 1: the projector whose value is computed
    eps,  # TOL.inside_float64 of the exact inversion
    shortcut,  # TOL.shortcut of the exact inversion
    coords,  # (n, 3) out: own's values, NaN where the remainder is outside its gamut
    found,  # (n,) bool out
    a0, a1, a2, XYZ_0,  # leader: node axes and grid (N_r, N_g, N_b, 3)
    b0, b1, b2, XYZ_1,  # follower: the same
    p0, e0, P0, o0, l0, f0, m0, s0, st0, t0, bd0,  # leader's inversion index (numba_backend.kernel_index)
    p1, e1, P1, o1, l1, f1, m1, s1, st1, t1, bd1,  # follower's
):  # fmt: skip
    """greedy.fill_in's eq. 22–23 per point in one pass: the other's light, the remainder, its exact inversion."""
    n = T.shape[0]
    for chunk in numba.prange((n + CHUNK - 1) // CHUNK):
        luts = ((a0, a1, a2, XYZ_0), (b0, b1, b2, XYZ_1))
        invs = ((p0, e0, P0, o0, l0, f0, m0, s0, st0, t0, bd0), (p1, e1, P1, o1, l1, f1, m1, s1, st1, t1, bd1))
        x = np.empty(6)
        for p in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            for j in range(3):
                x[3 * (1 - own) + j] = u_other[p, j]
            found[p] = _fill_point(luts, invs, eps, shortcut, T[p], g[p], x, own)
            for j in range(3):
                coords[p, j] = x[3 * own + j] if found[p] else np.nan


def fused(backend: Backend | str) -> bool:
    """True where the split's per-point work runs in these kernels: a numba search backend (numba, opencl);
    ``numpy`` keeps the vectorised reference paths."""
    return (backend if isinstance(backend, Backend) else get_backend(backend)).search == "numba"


def kernel_arrays(tetra: tuple[TetraLUT, TetraLUT]) -> list[np.ndarray]:
    """The LUT and index arrays :func:`search_kernel` and :func:`fill_kernel` take, in their order."""
    arrays = [_readonly(a) for t in tetra for a in (*t.nodes, t.XYZ)]
    return arrays + [_readonly(a) for t in tetra for a in kernel_index(t)]


def fill_points(tetra: tuple[TetraLUT, TetraLUT], T, g, u_other, own: int, check=None):
    """:func:`fill_kernel` on TetraLUTs: coords (n, 3) (NaN where not found) and found (n,) bool.

    In blocks of FILL_BLOCK points, ``check`` called before each (a caller's way to stop by raising).
    """
    n = len(T)
    coords, found = np.empty((n, 3)), np.zeros(n, dtype=bool)
    T, g, u_other = (np.ascontiguousarray(a, dtype=np.float64) for a in (T, g, u_other))
    arrays = kernel_arrays(tetra)
    for start in range(0, n, FILL_BLOCK):
        if check is not None:
            check()
        block = slice(start, start + FILL_BLOCK)
        fill_kernel(
            T[block],
            g[block],
            u_other[block],
            own,
            TOL.inside_float64,
            TOL.shortcut,
            coords[block],
            found[block],
            *arrays,
        )
    return coords, found
