"""The split search: every pair (I_1, I_2) that makes the colour, and the best of them.

Beyond the paper (its Sec. 6.2 admits the greedy choice misses splits that
exist). At a point Q of material k lit by both projectors, in linear-light
coordinates u_i ∈ [0, 1]³ (colorstation.lut.linearize), a split solves

    g_1 · LUT_1k(u_1) + g_2 · LUT_2k(u_2) = T',   T' = XYZ_des − XYZ_amb (eq. 19)

— three equations in six unknowns, so where one split exists a
three-dimensional family of them usually does. The search takes the one
nearest to mid-light for both projectors,

    min ‖u_1 − c‖² + ‖u_2 − c‖²   subject to the equation and the cube,

with c = ½ in every channel: both projectors as far from their limits as the
colour allows, so small registration and transport errors cannot push either
out of its cube. On a linearised LUT the problem is strictly convex, so its
solution is unique and continuous in (T', g_1, g_2): neighbouring pixels get
neighbouring splits without any filtering, and a seam can only appear where
the colour stops being feasible or the material changes.

The equation is solved by sequential linearisation: LUT_i(u') ≈ LUT_i(u) +
J_i (u' − u), then a projection onto {A u = b} ∩ [0, 1]⁶ (a small convex QP,
solved per pixel by a semismooth Newton method on its three-dimensional
dual, numba), repeated from the new point until the split is exact. J_i is a
secant over ±``SECANT_STEP`` rather than the Jacobian of the tetrahedron
holding u (eq. 8, 10): the tetrahedral LUT creases along every face, and
above all along the grey diagonal where the faces t_r = t_g = t_b meet, so
the nearest point of the exact Jacobians can jump from one side of a crease
to the other between neighbouring pixels; the secant is continuous in u, so
the whole iteration, and the split it settles on, is continuous in the
inputs. The equation itself is met exactly at the end (the secant only
decides which point of the family is taken). Finally the follower's value
is recomputed by exact inversion of the remainder (eq. 22–23) with the
search's leader value, so a found split is exact to the LUT. The paper's
1-D family (a share s of the target to each projector) is one line through
this feasible set; the search covers all of it, including splits where the
two projectors make different hues.

Two implementations of the same steps, in the same order: the fused kernel
(``split.fused``: each point's whole search in one numba pass, the default)
and :func:`search_split_reference` (over arrays, one kernel call per
linearisation; the ``numpy`` backend, and what the tests compare the kernel
with, to ``TOL.split_float64``).
"""

from __future__ import annotations

import numpy as np

from colorstation.invert import TetraLUT
from colorstation.invert.linalg import solve3_rows
from colorstation.split.fused import CHAIN, WARM_RTOL, fused, search_points
from colorstation.split.greedy import fill_in
from colorstation.split.kernels import (
    CHORD_RATIO,
    CHORD_REACH,
    FOLLOWER_MARGIN,
    LINEARISATIONS,
    MARGIN_RISE,
    MID,
    SETTLED_RTOL,
    STALL_RATIO,
    STALL_STEPS,
    project,
    secant_kernel,
)

BLOCK = 8192
"""Points the fused kernel solves between two calls of ``check``: ~13 ms of CPU on this machine's cores
(1.6 µs a point), so a cancelled search stops well within 50 ms. Each block is a parallel launch, and on
busy cores waking the sleeping threads costs a few milliseconds a launch (4096 before the kernel ran
without reference counts: the same stretch then). A multiple of ``fused.CHAIN``, so blocks cut no chain
and change no result."""


def _linearise(tlut: TetraLUT, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """LUT(u) (n, 3) and its secant J (n, 3, 3) over ±SECANT_STEP (one-sided at the cube's faces)."""
    F, J = np.empty((u.shape[0], 3)), np.empty((u.shape[0], 3, 3))
    secant_kernel(*tlut.nodes, tlut.XYZ, np.ascontiguousarray(u), F, J)
    return F, J


def search_split(
    tetra: tuple[TetraLUT, TetraLUT],
    T: np.ndarray,
    g: np.ndarray,
    keep: int = 0,
    backend: str = "numba",
    check=None,
    warm: bool = True,
    steps: np.ndarray | None = None,
    chord: bool = True,
    secants: np.ndarray | None = None,
    predict: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """The mid-light exact split of each target between two projectors.

    Arguments and result as :func:`search_split_reference`. With a numba
    search backend (``numba``, ``opencl``) the fused kernel
    (``split.fused.search_points``) solves blocks of ``BLOCK`` points,
    calling ``check`` before each; with ``numpy`` the vectorised reference.
    """
    if not fused(backend):
        return search_split_reference(tetra, T, g, keep, backend, check, warm, steps, chord, secants, predict)
    T = np.asarray(T, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    u, solved = np.empty((T.shape[0], 2, 3)), np.zeros(T.shape[0], dtype=bool)
    for start in range(0, T.shape[0], BLOCK):
        if check is not None:
            check()
        block = slice(start, start + BLOCK)
        u[block], solved[block], count, fresh = search_points(tetra, T[block], g[block], keep, warm, chord, predict)
        if steps is not None:
            steps[block] = count
        if secants is not None:
            secants[block] = fresh
    return u, solved


def search_split_reference(
    tetra: tuple[TetraLUT, TetraLUT],
    T: np.ndarray,
    g: np.ndarray,
    keep: int = 0,
    backend: str = "numba",
    check=None,
    warm: bool = True,
    steps: np.ndarray | None = None,
    chord: bool = True,
    secants: np.ndarray | None = None,
    predict: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """The mid-light exact split of each target, over arrays: one kernel call per step for all points.

    The points are taken in chains of ``fused.CHAIN`` consecutive ones
    (neighbouring pixels): the first of each starts from mid-light, every
    other, with ``warm``, from its predecessor's split and QP multipliers
    where ``fused.warm_from`` allows (and from mid-light again where that
    start does not settle). The neighbour's split is close to the point's,
    so a warm start settles in a step or two where mid-light takes several,
    and its QPs in a Newton step; the chains go position by position, all
    chains at once. With ``chord`` (and ``warm``) a warm-started point's
    steps reuse the chain's last secant while they stay within
    ``kernels.CHORD_REACH`` of where it was taken and cut the residual by
    ``kernels.CHORD_RATIO`` a step, its margin pass ends at a step that
    raised the residual ``kernels.MARGIN_RISE``-fold with the follower on
    its margin, and the pass without the margin starts from the better of
    the margin pass's start and end (docs/split.md, "Chord steps"). With
    ``predict`` (and ``chord``) a warm-started point whose two predecessors
    settled in the margin pass starts from ``fused.predicted_start`` where
    that lies within ``CHORD_REACH`` of the chain's secant (docs/split.md,
    "Predicted starts").

    Parameters
    ----------
    tetra : the TetraLUTs of material k of projectors 1 and 2 (linear-light nodes 0…1)
    T : (n, 3) T' = XYZ_des − XYZ_amb on the object, cd/m² (eq. 19)
    g : (n, 2) form factors g_1, g_2 at the points (eq. 4–5, 17)
    keep : 0 or 1, the projector whose searched value is kept: the other's is
        recomputed exactly at the end (where that fails, ``keep``'s instead)
    backend : inversion backend
    check : called before every linearisation (a caller's way to stop a long
        search by raising, colorstation.split.overlap's ``cancelled``)
    warm : False starts every point from mid-light (the search before warm starts)
    steps : (n,) int array or None; filled with each point's LUT evaluations, all passes
    chord : False takes a fresh secant at every step and leaves the margin pass by
        the stall test only (the warm search before chord steps)
    secants : (n,) int array or None; filled with each point's fresh secants
        (12 LUT evaluations each), all passes
    predict : False starts every warm point from its predecessor's split (the
        search before predicted starts)

    Returns
    -------
    u : (n, 2, 3) linear-light coordinates of both projectors
    solved : (n,) bool, True where u reproduces T' exactly (to the LUT)
    """
    T = np.asarray(T, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    n = T.shape[0]
    state = _State(n)
    refine = predict and chord and warm
    for position in range(CHAIN if warm else 1):
        rows = np.arange(position, n, CHAIN) if warm else np.arange(n)
        started = np.zeros(rows.size, dtype=bool)
        if position > 0:
            before = rows - 1
            # the chain's last secant carries over whatever the point starts from (the kernel's work arrays)
            state.J[rows], state.at[rows] = state.J[before], state.at[before]
            started = state.solved[before] & _warm_from(T, g, rows, before)
            state.u[rows[started]] = state.u[before[started]]
            state.mu[rows[started]] = state.mu[before[started]]
            if predict and chord and position > 1:
                _predict(g, state, rows[started], before[started], keep)
        _solve(tetra, T, g, state, rows, started & (chord and warm), keep, warm, refine, backend, check)
        # the cold search where the warm start did not settle, as if there were no predecessor
        again = rows[started & ~state.solved[rows]]
        state.u[again], state.mu[again] = MID, 0.0
        _solve(tetra, T, g, state, again, np.zeros(again.size, dtype=bool), keep, warm, refine, backend, check)
        counted = state.run[rows - 1] + 1 if position > 0 else 0
        state.run[rows] = np.where(state.margin[rows], np.where(started, counted, 1), 0)
        rest = rows[~state.solved[rows]]
        state.u[rest], state.solved[rest] = complete_split(tetra, T[rest], g[rest], state.u[rest], keep, backend)
    if steps is not None:
        steps[:] = state.steps
    if secants is not None:
        secants[:] = state.secants
    return state.u, state.solved


class _State:
    """Every point's search state over arrays, as the fused kernel keeps it per chain: the split u (n, 2, 3),
    the last QP's μ (n, 3), the chain's last secant J (n, 3, 6) of both LUTs and where it was taken, at
    (n, 6) (inf: none yet), solved (n,), settled in the margin pass (n,), the chain's run of such points
    ending at each, each warm from its predecessor (n,), and the counts of LUT evaluations and fresh
    secants (n,)."""

    def __init__(self, n: int):
        self.u = np.full((n, 2, 3), MID)
        self.mu = np.zeros((n, 3))
        self.J = np.zeros((n, 3, 6))
        self.at = np.full((n, 6), np.inf)
        self.solved = np.zeros(n, dtype=bool)
        self.margin = np.zeros(n, dtype=bool)
        self.run = np.zeros(n, dtype=np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.secants = np.zeros(n, dtype=np.int64)


def _predict(g, state, rows, before, keep):
    """fused.predicted_start over arrays at ``rows`` whose predecessors ``before`` end a run of two or more,
    where it lies within CHORD_REACH of the chain's secant: their u and mu set to it. In place."""
    two = state.run[before] >= 2
    rows, before = rows[two], before[two]
    e = 2.0 * state.mu[before] - state.mu[before - 1]
    A = np.repeat(g[rows], 3, axis=1)[:, None, :] * state.J[rows]
    w = MID - (A[:, 0] * e[:, 0, None] + A[:, 1] * e[:, 1, None] + A[:, 2] * e[:, 2, None])
    lo, hi = np.zeros((2, 3)), np.ones((2, 3))
    lo[1 - keep], hi[1 - keep] = FOLLOWER_MARGIN, 1.0 - FOLLOWER_MARGIN
    v = np.clip(w, lo.reshape(6), hi.reshape(6))
    near = (np.abs(v - state.at[rows]) <= CHORD_REACH).all(axis=1)
    state.u[rows[near]] = v[near].reshape(-1, 2, 3)
    state.mu[rows[near]] = e[near]


def _warm_from(T, g, p, q):
    """fused.warm_from over arrays: (len(p),) bool, point q's split may start point p's search."""
    scale = np.abs(T[p]).max(axis=1)
    near_T = (np.abs(T[p] - T[q]) <= WARM_RTOL * scale[:, None]).all(axis=1)
    return near_T & (np.abs(g[p] - g[q]) <= WARM_RTOL * g[p]).all(axis=1)


def _solve(tetra, T, g, state, rows, chord, keep, warm, refine, backend, check):
    """Both passes at ``rows`` from their u and mu: with the follower's margin, then without from where the
    first stopped (where that does not settle, the colour needs the other projector at a limit); ``chord``
    (len(rows),) bool: the rows searched with chord steps, which start the second pass from where the first
    started where its residual was lower there. In place."""
    start = state.u[rows].copy()
    for margin in (FOLLOWER_MARGIN, 0.0):
        left = ~state.solved[rows]
        rest = rows[left]
        s = state
        s.u[rest], s.mu[rest], s.J[rest], s.at[rest], s.solved[rest], n, m, rose = _iterate(
            tetra, T[rest], g[rest], s.u[rest], s.mu[rest], s.J[rest], s.at[rest], chord[left], keep, margin, warm,
            refine, backend, check,
        )  # fmt: skip
        s.steps[rest] += n
        s.secants[rest] += m
        s.margin[rest] = s.solved[rest] & (margin > 0.0)
        back = chord[left] & rose
        s.u[rest[back]] = start[left][back]


def _iterate(tetra, T, g, u, mu, J, at, chord, keep, margin, warm, refine, backend, check=None):
    """Sequential linearisation from ``u`` (n, 2, 3); returns (u, mu, J, at, settled, steps, secants, rose),
    settled splits exact.

    mu (n, 3): each point's QP multipliers to start from; ``warm`` False starts every QP from zeros.
    J (n, 3, 6), at (n, 6): each point's last secant and where it was taken; ``chord`` (n,) bool: the points
    whose steps reuse it (fused._iterate_point's rule); ``refine``: a point settling with the margin leaves
    the multipliers of its exact split (fused._settled_multipliers). rose (n,) bool: stopped unsettled at a
    residual above the one the pass started from.
    """
    u, mu, J, at = u.copy(), mu.copy(), J.copy(), at.copy()
    n = T.shape[0]
    solved, rose = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    steps, secants = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    other = 1 - keep
    active = np.arange(n)
    history = np.full((n, STALL_STEPS), np.inf)  # relative residuals of the last steps
    first = np.full(n, np.inf)
    for step in range(LINEARISATIONS):
        if check is not None:
            check()
        steps[active] += 1
        F, Jn = zip(*(_linearise(tetra[i], u[active, i]) for i in range(2)))
        residual = T[active] - g[active, 0, None] * F[0] - g[active, 1, None] * F[1]
        relative = np.abs(residual).max(axis=1) / np.abs(T[active]).max(axis=1)
        stalled = relative > STALL_RATIO * history[active, 0]
        diverged = relative > MARGIN_RISE * history[active, -1]
        fell = relative <= CHORD_RATIO * history[active, -1]
        history[active] = np.column_stack([history[active, 1:], relative])
        if step == 0:
            first[:] = relative
        # close enough: the other's value by exact inversion; where that is just outside its
        # gamut (it sits at a limit) the iteration goes on, so the remainder comes ever closer
        close = np.flatnonzero(relative <= SETTLED_RTOL)
        coords, found = fill_in(tetra, T[active[close]], g[active[close]], u[active[close], keep], other, backend)
        done = close[found]
        if refine and margin > 0.0:  # u is still the QP's point here: the fill moves the other's value
            rows = active[done]
            mu[rows] += _settled_multipliers(J[rows], g[rows], u[rows].reshape(-1, 6), residual[done], other)
        u[active[done], other] = coords[found]
        solved[active[done]] = True
        leave = stalled
        if margin > 0.0:
            follower = u[active, other]
            on_margin = ((follower <= margin) | (follower >= 1.0 - margin)).any(axis=1)
            leave = leave | (chord[active] & diverged & on_margin)
        gone = np.setdiff1d(np.flatnonzero(leave), done, assume_unique=True)
        rose[active[gone]] = relative[gone] > first[active[gone]]
        rest = np.setdiff1d(np.flatnonzero(~leave), done, assume_unique=True)
        active, residual, fell = active[rest], residual[rest], fell[rest]
        if active.size == 0:
            break
        x = u[active].reshape(-1, 6)
        near = (np.abs(x - at[active]) <= CHORD_REACH).all(axis=1)
        fresh = active[~(chord[active] & fell & near)]
        taken = ~(chord[active] & fell & near)
        J[fresh] = np.concatenate([Jn[0][rest][taken], Jn[1][rest][taken]], axis=2)
        at[fresh] = x[taken]
        secants[fresh] += 1
        A = np.repeat(g[active], 3, axis=1)[:, None, :] * J[active]
        Ax = A[:, :, 0] * x[:, 0, None]
        for j in range(1, 6):  # summed in the fused kernel's order, so both paths agree to the bit
            Ax += A[:, :, j] * x[:, j, None]
        b = residual + Ax
        if not warm:
            mu[active] = 0.0
        v, mu[active] = _project_with_margin(np.ascontiguousarray(A), b, other, margin, mu[active])
        u[active] = v.reshape(-1, 2, 3)
    return u, mu, J, at, solved, steps, secants, rose


def _settled_multipliers(J, g, x, r, other):
    """fused._settled_multipliers over arrays: Δμ (n, 3) from the secants J (n, 3, 6), form factors g (n, 2),
    the QP's points x (n, 6) (free: strictly inside the cube with the other's margin) and residuals r (n, 3)."""
    lo, hi = np.zeros((2, 3)), np.ones((2, 3))
    lo[other], hi[other] = FOLLOWER_MARGIN, 1.0 - FOLLOWER_MARGIN
    free = (lo.reshape(6) < x) & (x < hi.reshape(6))
    A = np.repeat(g, 3, axis=1)[:, None, :] * J
    H = np.zeros((len(x), 3, 3))
    for j in range(6):  # in the kernel's order, so both paths agree to the bit
        a = np.where(free[:, j, None], A[:, :, j], 0.0)
        H += a[:, :, None] * a[:, None, :]
    return np.where((free.sum(axis=1) >= 3)[:, None], -solve3_rows(H, r), 0.0)


def _project_with_margin(A, b, other, margin, mu):
    """QP solutions (n, 6) and their multipliers (n, 3), the other projector kept ``margin`` inside its cube
    where possible; each QP starts from ``mu`` (n, 3).

    Where even the whole cube has no solution, the diverged dual's clipped
    point: a corner of the cube in the direction the colour lies, from which
    the next linearisation starts.
    """
    lo, hi = np.zeros((2, 3)), np.ones((2, 3))
    lo[other], hi[other] = margin, 1.0 - margin
    v, ok, mu = np.empty((A.shape[0], 6)), np.zeros(A.shape[0], dtype=bool), np.ascontiguousarray(mu)
    project(A, b, lo.reshape(6), hi.reshape(6), v, ok, mu)
    if not ok.all():
        bad = np.flatnonzero(~ok)
        w, mu_bad = np.empty((bad.size, 6)), np.zeros((bad.size, 3))  # an infeasible QP left zeros
        project(
            np.ascontiguousarray(A[bad]),
            np.ascontiguousarray(b[bad]),
            np.zeros(6),
            np.ones(6),
            w,
            np.zeros(bad.size, dtype=bool),
            mu_bad,
        )
        v[bad], mu[bad] = w, mu_bad
    return v, mu


def complete_split(tetra, T, g, u, keep, backend="numba"):
    """Make each split u (n, 2, 3) exact by recomputing one value (:func:`split_greedy.fill_in`).

    The other projector's value is recomputed; where its remainder lies
    outside its gamut, ``keep``'s is recomputed instead.
    """
    u = u.copy()
    solved = np.zeros(len(T), dtype=bool)
    for own in (1 - keep, keep):
        rest = np.flatnonzero(~solved)
        coords, found = fill_in(tetra, T[rest], g[rest], u[rest, 1 - own], own, backend)
        u[rest[found], own] = coords[found]
        solved[rest[found]] = True
    return u, solved
