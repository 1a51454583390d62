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
from colorstation.split.fused import fused, search_points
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
so a cancelled search stops well within 50 ms."""


def _linearise(tlut: TetraLUT, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """LUT(u) (n, 3) and its secant J (n, 3, 3) over ±SECANT_STEP (one-sided at the cube's faces)."""
    F, J = np.empty((u.shape[0], 3)), np.empty((u.shape[0], 3, 3))
    secant_kernel(*tlut.nodes, tlut.XYZ, np.ascontiguousarray(u), F, J)
    return F, J


def search_split(
    tetra: tuple[TetraLUT, TetraLUT], T: np.ndarray, g: np.ndarray, keep: int = 0, backend: str = "numba", check=None
) -> tuple[np.ndarray, np.ndarray]:
    """The mid-light exact split of each target between two projectors.

    Arguments and result as :func:`search_split_reference`. With a numba
    search backend (``numba``, ``opencl``) the fused kernel
    (``split.fused.search_points``) solves blocks of ``BLOCK`` points,
    calling ``check`` before each; with ``numpy`` the vectorised reference.
    """
    if not fused(backend):
        return search_split_reference(tetra, T, g, keep, backend, check)
    T = np.asarray(T, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    u, solved = np.empty((T.shape[0], 2, 3)), np.zeros(T.shape[0], dtype=bool)
    for start in range(0, T.shape[0], BLOCK):
        if check is not None:
            check()
        block = slice(start, start + BLOCK)
        u[block], solved[block] = search_points(tetra, T[block], g[block], keep)
    return u, solved


def search_split_reference(
    tetra: tuple[TetraLUT, TetraLUT], T: np.ndarray, g: np.ndarray, keep: int = 0, backend: str = "numba", check=None
) -> tuple[np.ndarray, np.ndarray]:
    """The mid-light exact split of each target, over arrays: one kernel call per step for all points.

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
    # with the margin first; where that does not settle (the colour needs the other projector
    # at a limit), again without it from where the first pass stopped
    for margin in (FOLLOWER_MARGIN, 0.0):
        rest = np.flatnonzero(~solved)
        u[rest], solved[rest] = _iterate(tetra, T[rest], g[rest], u[rest], keep, margin, backend, check)
    rest = np.flatnonzero(~solved)
    u[rest], solved[rest] = complete_split(tetra, T[rest], g[rest], u[rest], keep, backend)
    return u, solved


def _iterate(tetra, T, g, u, keep, margin, backend, check=None):
    """Sequential linearisation from ``u`` (n, 2, 3); returns (u, settled) with settled splits exact."""
    u = u.copy()
    solved = np.zeros(T.shape[0], dtype=bool)
    other = 1 - keep
    active = np.arange(T.shape[0])
    history = np.full((T.shape[0], STALL_STEPS), np.inf)  # relative residuals of the last steps
    for _ in range(LINEARISATIONS):
        if check is not None:
            check()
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
        u[active] = _project_with_margin(np.ascontiguousarray(A), b, other, margin).reshape(-1, 2, 3)
    return u, solved


def _project_with_margin(A, b, other, margin):
    """QP solutions (n, 6), the other projector kept ``margin`` inside its cube where possible.

    Where even the whole cube has no solution, the diverged dual's clipped
    point: a corner of the cube in the direction the colour lies, from which
    the next linearisation starts.
    """
    lo, hi = np.zeros((2, 3)), np.ones((2, 3))
    lo[other], hi[other] = margin, 1.0 - margin
    v, ok = np.empty((A.shape[0], 6)), np.zeros(A.shape[0], dtype=bool)
    project(A, b, lo.reshape(6), hi.reshape(6), v, ok)
    if not ok.all():
        bad = np.flatnonzero(~ok)
        w = np.empty((bad.size, 6))
        project(
            np.ascontiguousarray(A[bad]),
            np.ascontiguousarray(b[bad]),
            np.zeros(6),
            np.ones(6),
            w,
            np.zeros(bad.size, dtype=bool),
        )
        v[bad] = w
    return v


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
