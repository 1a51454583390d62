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
from colorstation.split.fused import CHAIN, WARM_RTOL, fused, search_points
from colorstation.split.greedy import fill_in
from colorstation.split.kernels import (
    FOLLOWER_MARGIN,
    LINEARISATIONS,
    MID,
    SETTLED_RTOL,
    STALL_RATIO,
    STALL_STEPS,
    project,
    secant_kernel,
)

BLOCK = 4096
"""Points the fused kernel solves between two calls of ``check``: a few milliseconds of work,
so a cancelled search stops well within 50 ms. A multiple of ``fused.CHAIN``, so blocks cut
no chain and change no result."""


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
) -> tuple[np.ndarray, np.ndarray]:
    """The mid-light exact split of each target between two projectors.

    Arguments and result as :func:`search_split_reference`. With a numba
    search backend (``numba``, ``opencl``) the fused kernel
    (``split.fused.search_points``) solves blocks of ``BLOCK`` points,
    calling ``check`` before each; with ``numpy`` the vectorised reference.
    """
    if not fused(backend):
        return search_split_reference(tetra, T, g, keep, backend, check, warm, steps)
    T = np.asarray(T, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    u, solved = np.empty((T.shape[0], 2, 3)), np.zeros(T.shape[0], dtype=bool)
    for start in range(0, T.shape[0], BLOCK):
        if check is not None:
            check()
        block = slice(start, start + BLOCK)
        u[block], solved[block], count = search_points(tetra, T[block], g[block], keep, warm)
        if steps is not None:
            steps[block] = count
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
) -> tuple[np.ndarray, np.ndarray]:
    """The mid-light exact split of each target, over arrays: one kernel call per step for all points.

    The points are taken in chains of ``fused.CHAIN`` consecutive ones
    (neighbouring pixels): the first of each starts from mid-light, every
    other, with ``warm``, from its predecessor's split and QP multipliers
    where ``fused.warm_from`` allows (and from mid-light again where that
    start does not settle). The neighbour's split is close to the point's,
    so a warm start settles in a step or two where mid-light takes several,
    and its QPs in a Newton step; the chains go position by position, all
    chains at once.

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

    Returns
    -------
    u : (n, 2, 3) linear-light coordinates of both projectors
    solved : (n,) bool, True where u reproduces T' exactly (to the LUT)
    """
    T = np.asarray(T, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    n = T.shape[0]
    u = np.full((n, 2, 3), MID)
    solved = np.zeros(n, dtype=bool)
    count = np.zeros(n, dtype=np.int64)
    mu = np.zeros((n, 3))  # each point's last QP multipliers (kernels.project_one)
    for position in range(CHAIN if warm else 1):
        rows = np.arange(position, n, CHAIN) if warm else np.arange(n)
        started = np.zeros(rows.size, dtype=bool)
        if position > 0:
            before = rows - 1
            started = solved[before] & _warm_from(T, g, rows, before)
            u[rows[started]] = u[before[started]]
            mu[rows[started]] = mu[before[started]]
        _solve(tetra, T, g, u, mu, solved, count, rows, keep, warm, backend, check)
        # the cold search where the warm start did not settle, as if there were no predecessor
        again = rows[started & ~solved[rows]]
        u[again], mu[again] = MID, 0.0
        _solve(tetra, T, g, u, mu, solved, count, again, keep, warm, backend, check)
        rest = rows[~solved[rows]]
        u[rest], solved[rest] = complete_split(tetra, T[rest], g[rest], u[rest], keep, backend)
    if steps is not None:
        steps[:] = count
    return u, solved


def _warm_from(T, g, p, q):
    """fused.warm_from over arrays: (len(p),) bool, point q's split may start point p's search."""
    scale = np.abs(T[p]).max(axis=1)
    near_T = (np.abs(T[p] - T[q]) <= WARM_RTOL * scale[:, None]).all(axis=1)
    return near_T & (np.abs(g[p] - g[q]) <= WARM_RTOL * g[p]).all(axis=1)


def _solve(tetra, T, g, u, mu, solved, count, rows, keep, warm, backend, check):
    """Both passes at ``rows`` from their u and mu: with the follower's margin, then without from where the
    first stopped (where that does not settle, the colour needs the other projector at a limit). In place."""
    for margin in (FOLLOWER_MARGIN, 0.0):
        rest = rows[~solved[rows]]
        u[rest], mu[rest], solved[rest], n = _iterate(
            tetra, T[rest], g[rest], u[rest], mu[rest], keep, margin, warm, backend, check
        )
        count[rest] += n


def _iterate(tetra, T, g, u, mu, keep, margin, warm, backend, check=None):
    """Sequential linearisation from ``u`` (n, 2, 3); returns (u, mu, settled, steps), settled splits exact.

    mu (n, 3): each point's QP multipliers to start from; ``warm`` False starts every QP from zeros.
    """
    u, mu = u.copy(), mu.copy()
    solved = np.zeros(T.shape[0], dtype=bool)
    steps = np.zeros(T.shape[0], dtype=np.int64)
    other = 1 - keep
    active = np.arange(T.shape[0])
    history = np.full((T.shape[0], STALL_STEPS), np.inf)  # relative residuals of the last steps
    for _ in range(LINEARISATIONS):
        if check is not None:
            check()
        steps[active] += 1
        F, J = zip(*(_linearise(tetra[i], u[active, i]) for i in range(2)))
        residual = T[active] - g[active, 0, None] * F[0] - g[active, 1, None] * F[1]
        relative = np.abs(residual).max(axis=1) / np.abs(T[active]).max(axis=1)
        stalled = relative > STALL_RATIO * history[active, 0]
        history[active] = np.column_stack([history[active, 1:], relative])
        # close enough: the other's value by exact inversion; where that is just outside its
        # gamut (it sits at a limit) the iteration goes on, so the remainder comes ever closer
        close = np.flatnonzero(relative <= SETTLED_RTOL)
        coords, found = fill_in(tetra, T[active[close]], g[active[close]], u[active[close], keep], other, backend)
        done = close[found]
        u[active[done], other] = coords[found]
        solved[active[done]] = True
        rest = np.setdiff1d(np.flatnonzero(~stalled), done, assume_unique=True)
        active, residual = active[rest], residual[rest]
        if active.size == 0:
            break
        A = np.concatenate([g[active, i, None, None] * J[i][rest] for i in range(2)], axis=2)
        x = u[active].reshape(-1, 6)
        Ax = A[:, :, 0] * x[:, 0, None]
        for j in range(1, 6):  # summed in the fused kernel's order, so both paths agree to the bit
            Ax += A[:, :, j] * x[:, j, None]
        b = residual + Ax
        if not warm:
            mu[active] = 0.0
        v, mu[active] = _project_with_margin(np.ascontiguousarray(A), b, other, margin, mu[active])
        u[active] = v.reshape(-1, 2, 3)
    return u, mu, solved, steps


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
