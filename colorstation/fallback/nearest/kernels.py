"""Numba kernel of the nearest-ΔE* fallback (eq. 14): a tabled start, candidates, projected Gauss-Newton.

Per pixel (gamut_model has the model and the argument conventions):

1. the target of eq. 15 is mapped to the reference Lab q (``reference_Lab``);
   its voxel's start (``lookup.table_start``: the optimum at the voxel centre without
   ambient light, moved along its slope to q) is refined by ``gauss_newton``
   on the node box with the pixel's own residual;
2. the voxel's boundary candidates (and, for ΔE00, interior ones) are scored
   against that optimum's E² (gamut_index explains why they are a spread);
   one that is lower, another basin, is refined too and kept if better;
3. an escape probe (``escape``) tries the second node of any coordinate left
   in its first cell, where a real projector's crosstalk sets in and the
   black bound often holds a local minimum; if E² is lower there, Gauss-Newton runs again.

A first run that ends at E² ≤ EXACT (an in-gamut target's inversion) skips 2 and 3.

Pixels come in blocks of consecutive rows; a pixel that continues the
previous one smoothly (same colour, close g and ambient: a region of a
frame) skips 2 and 3 and starts 1 from the previous optimum, except every
RESCORE-th, which runs 1–3 from the previous optimum instead of the table's.

The per-pixel functions that take the LUT's arrays (``_nearest_block``, ``gauss_newton``,
``objective_at``, ``lookup.best_candidate``) are compiled without numba's reference counting
(``invert.compile_options.NO_REFCOUNTS``): they allocate nothing, and with it every call took and dropped a
reference to each of its ~10 arrays, an atomic operation on a counter the other threads share
(~30 a random pixel, a quarter of its time). They are compiled with fused multiply-adds too
(``invert.compile_options.FAST_ARITHMETIC``, which keeps NaN and ∞ tests as IEEE has them), and those below
the block's test of a pixel's finiteness with reassociation too (``REORDERED_ARITHMETIC``).

Its reference is the independent brute force of reference.py (``brute_force_numpy``), not a copy.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from colorstation.fallback.nearest.lookup import best_candidate, prefetch_samples, table_start, voxel_of
from colorstation.fallback.nearest.model import (
    apply,
    clip,
    evaluate,
    forward_jacobian,
    objective_above,
    pixel_row,
    reference_Lab,
)
from colorstation.fallback.nearest.prefetch import prefetch
from colorstation.invert.compile_options import FAST_ARITHMETIC, NO_REFCOUNTS, REORDERED_ARITHMETIC
from colorstation.invert.interpolate import tetra_path
from colorstation.invert.linalg import solve3

ITERATIONS = 16
"""Gauss-Newton iterations at most per run (about 2 are used for unrelated pixels, 1 in a frame)."""
TRUST_START = 0.25
"""First Gauss-Newton step bound (node units, ∞-norm): a quarter of the cube,
so that the unreachable full step of a far target does not jump across it."""
HALVINGS = 6
"""Back-tracking halvings of a step before the search stops (2⁻⁵ of the step is the last tried)."""
EXPAND = 1.5
"""A step whose E² reduction exceeds this multiple of the model's prediction is extended:
a large residual in a nearly flat cell, whose neighbour descends further."""
EXPANSIONS = 4
"""Doublings of such a step at most (16 times the accepted step)."""
U_TOLERANCE = 1e-5
"""A step shorter than this (node units, 2/3 of a 16-bit drive level) ends the refinement."""
VANISHING = 0.5
"""... unless it removes this share of E² or more: a vanishing residual (an in-gamut target), whose
last step, however short, is taken, so that it converges to its exact inversion."""
SETTLED = 0.01
"""ΔE by which a whole step that stays in the current tetrahedron is predicted to lower E at most for the
run to end without it: F is linear there, so the model errs by the Lab curvature alone. Never met where the
residual vanishes (predicted fall ≈ E²), so an in-gamut target still converges to its inversion."""
PROGRESS = 1e-4
"""A step lowering E² by less than this share ends it (E changes by 5e-5 of itself: 0.002 at ΔE 40)."""
TRUSTED = 0.1
"""The model is trusted to say convergence once its last prediction of the fall of E² was this close."""
RESTARTS = 2
"""Escape probes at most after convergence (each may restart Gauss-Newton)."""
BLOCK = 32
"""Consecutive pixels solved in order by one thread (fixed, so the result does not depend on
the number of threads): neighbours in an image have nearly the same optimum."""
RESCORE = 8
"""A pixel similar to the previous one starts Gauss-Newton from its optimum, without candidates
or escape probes, except every RESCORE-th, which is solved in full (with the previous optimum
as one more candidate): a basin that stops being the best is left within RESCORE pixels."""
EXACT = 1e-12
"""E² (ΔE 1e-6) at or below which the first run's optimum is an in-gamut target's inversion: E ≥ 0, so
no candidate or escape probe can beat it by more than this, and neither is tried."""
SIMILAR_G = 0.02
"""Similar pixels: form factors within 2 % ..."""
SIMILAR_AMBIENT = 0.005
"""... ambient within 0.5 % of the white's Y per component ..."""
SIMILAR_LAB = 0.5
"""... and desired colours within ΔE*ab 0.5 (the same material and variant, or a smooth texture)."""


@nb.njit(cache=True, error_model="numpy")
def forward_at(u, grid, XYZ):
    """F(u) and dF/du (``forward_jacobian``) at node coordinates u (3-tuple), for tests."""
    F, J, _, _, _ = forward_jacobian(grid, XYZ, u)
    return F, J


@nb.njit(cache=True, error_model="numpy", fastmath=REORDERED_ARITHMETIC, **NO_REFCOUNTS)
def objective_at(u, pixel, grid, XYZ, bound):
    """E² at node coordinates u (3-tuple), or a lower bound of it that reaches ``bound`` (``objective_above``):
    the second compiled copy of the interpolation (Gauss-Newton holds the first), for probes; the
    Jacobian it does not use is never computed."""
    return objective_above(forward_jacobian(grid, XYZ, u)[0], pixel, bound)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _column(u, a, J, t, v, box, grid, XYZ):
    """dF/du_a at u, one-sided into the box where u_a is on a bound (v: the cell's vertex 000 in XYZ).

    On a bound t_a is 0 (1), and the tetrahedron at u is the one entered by
    moving u_a alone unless another t equals it. Then the entered one's edge
    along a is taken from the cell's vertices: it starts where the axes that
    precede a on that tetrahedron's path (those with t above 0, resp. at 1)
    have been walked.
    """
    if u[a] > box[0, a] and u[a] < box[1, a]:
        return J[a]
    if not ((a != 0 and t[0] == t[a]) or (a != 1 and t[1] == t[a]) or (a != 2 and t[2] == t[a])):
        return J[a]
    inv_width, counts = grid[1], grid[2]
    lower = u[a] <= box[0, a]
    stride = (3 * counts[1] * counts[2], 3 * counts[2], 3)
    s = v
    for b in range(3):
        if b != a and ((lower and t[b] > 0.0) or (not lower and t[b] >= 1.0)):
            s += stride[b]
    e = s + stride[a]
    w = inv_width[a, 0 if lower else counts[a] - 2]
    return (w * (XYZ[e] - XYZ[s]), w * (XYZ[e + 1] - XYZ[s + 1]), w * (XYZ[e + 2] - XYZ[s + 2]))


@nb.njit(cache=True, inline="always", error_model="numpy")
def _moved_t(t, d, w):
    """The fractional coordinates after the step d (node units) from t in the same cell (w = dt/du)."""
    return (
        t[0] + d[0] * w[0] if d[0] != 0.0 else t[0],
        t[1] + d[1] * w[1] if d[1] != 0.0 else t[1],
        t[2] + d[2] * w[2] if d[2] != 0.0 else t[2],
    )


@nb.njit(cache=True, inline="always", error_model="numpy")
def _inside(t, u, d, w, box):
    """Whether the step d (node units) from u, at fractional coordinates t, keeps to their tetrahedron (w =
    dt/du): the same cell and path (``tetra_path``), where F is linear (F + J·d exactly). A coordinate
    that moves onto a node or the box's bound is taken as leaving it (``_cell`` puts a node in the next cell)."""
    x, y, z = _moved_t(t, d, w)
    for a, ta in ((0, x), (1, y), (2, z)):
        if d[a] != 0.0 and not (0.0 < ta < 1.0 and box[0, a] < u[a] + d[a] < box[1, a]):
            return False
    here, there = tetra_path(t[0], t[1], t[2]), tetra_path(x, y, z)
    return here[0] == there[0] and here[1] == there[1] and here[3] == there[3] and here[4] == there[4]


@nb.njit(cache=True, inline="always", error_model="numpy")
def _linear(F, J, d):
    """F + J·d, J as three columns (3-tuples): the interpolation after a step d inside its tetrahedron, and
    with r and dr/du the residual the linear model predicts after the step d."""
    return (
        F[0] + J[0][0] * d[0] + J[1][0] * d[1] + J[2][0] * d[2],
        F[1] + J[0][1] * d[0] + J[1][1] * d[1] + J[2][1] * d[2],
        F[2] + J[0][2] * d[0] + J[1][2] * d[1] + J[2][2] * d[2],
    )


@nb.njit(cache=True, inline="always", error_model="numpy")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@nb.njit(cache=True, error_model="numpy", fastmath=REORDERED_ARITHMETIC, **NO_REFCOUNTS)
def gauss_newton(u, pixel, grid, XYZ, box, iterations):
    """Projected Gauss-Newton on the node box from ``u`` (3-tuple); returns (u, E², F(u)).

    A coordinate on a bound whose one-sided derivative points out of the box
    is held (the active set); the normal equations are solved for the
    others, the step is bounded by a trust radius, projected onto the box and
    halved until E² decreases; a step that beat the model's prediction by
    EXPAND is doubled while E² keeps falling. In gamut the residual can
    vanish and the step is Newton's, so an in-gamut target converges to its
    exact inversion.

    One loop with one evaluation of E² (the start's, then each trial point's), so that the
    evaluation is inlined once: called, its arguments and results cost a tenth of the time. A
    trial point in the current point's tetrahedron takes F + J·d there (F is linear) instead of
    interpolating; a whole step that stays in it and is predicted to lower E by at most SETTLED
    ends the run without a trial (the model errs by the Lab curvature alone).
    """
    zero = (0.0, 0.0, 0.0)
    f, r, M, J, t, F, v, w = np.inf, zero, (zero, zero, zero), (zero, zero, zero), zero, zero, 0, zero
    q0 = q1 = q2 = step = zero
    trust, trusted, it, s = TRUST_START, False, 0, 0.0
    accepted, expanding, tries, searching = False, False, 0, False
    best = (u, f, r, M, J, t, F, v, w)
    trial = u
    while True:
        e = (trial[0] - u[0], trial[1] - u[1], trial[2] - u[2])
        if searching and _inside(t, u, e, w, box):  # a trial in u's tetrahedron: F is linear, no interpolation
            F_t, J_t, t_t, v_t, w_t = _linear(F, J, e), J, _moved_t(t, e, w), v, w
        else:
            F_t, J_t, t_t, v_t, w_t = forward_jacobian(grid, XYZ, trial)
        f_t, r_t, M_t = evaluate(F_t, pixel)
        if not searching:  # the start
            u, f, r, M, J, t, F, v, w = trial, f_t, r_t, M_t, J_t, t_t, F_t, v_t, w_t
        else:
            # the line search: halvings until E² falls, then (if the model was too pessimistic) doublings
            more = False
            if f_t < best[1]:
                best = (trial, f_t, r_t, M_t, J_t, t_t, F_t, v_t, w_t)
                if not accepted:
                    accepted, tries = True, 0
                    model = _linear(r, (q0, q1, q2), e)
                    predicted = f - _dot(model, model)
                    expanding = f - f_t > EXPAND * predicted
                    trusted = abs(f - f_t - predicted) <= TRUSTED * predicted
                if expanding and tries < EXPANSIONS:
                    s, tries, more = s * 2.0, tries + 1, True
            elif not accepted and tries + 1 < HALVINGS:
                s, tries, more = s * 0.5, tries + 1, True
            if more:
                trial = clip(u, step, s, box)
                continue
            if not accepted:
                break
            moved = max(abs(best[0][0] - u[0]), abs(best[0][1] - u[1]), abs(best[0][2] - u[2]))
            progress = f - best[1]
            u, f, r, M, J, t, F, v, w = best
            trust = min(1.0, 2.0 * max(moved, trust))
            if moved < U_TOLERANCE or progress <= PROGRESS * f:
                break
        if it == iterations:
            break
        it += 1
        q0 = apply(M, _column(u, 0, J, t, v, box, grid, XYZ))  # columns of dr/du
        q1 = apply(M, _column(u, 1, J, t, v, box, grid, XYZ))
        q2 = apply(M, _column(u, 2, J, t, v, box, grid, XYZ))
        grad = (_dot(q0, r), _dot(q1, r), _dot(q2, r))
        free = (
            not ((u[0] <= box[0, 0] and grad[0] > 0.0) or (u[0] >= box[1, 0] and grad[0] < 0.0)),
            not ((u[1] <= box[0, 1] and grad[1] > 0.0) or (u[1] >= box[1, 1] and grad[1] < 0.0)),
            not ((u[2] <= box[0, 2] and grad[2] > 0.0) or (u[2] >= box[1, 2] and grad[2] < 0.0)),
        )
        A0 = (
            _dot(q0, q0) if free[0] else 1.0,
            _dot(q0, q1) if free[0] and free[1] else 0.0,
            _dot(q0, q2) if free[0] and free[2] else 0.0,
        )
        A1 = (A0[1], _dot(q1, q1) if free[1] else 1.0, _dot(q1, q2) if free[1] and free[2] else 0.0)
        A2 = (A0[2], A1[2], _dot(q2, q2) if free[2] else 1.0)
        step = solve3(
            (A0, A1, A2), (-grad[0] if free[0] else 0.0, -grad[1] if free[1] else 0.0, -grad[2] if free[2] else 0.0)
        )
        length = max(abs(step[0]), abs(step[1]), abs(step[2]))
        if not length > 0.0:
            break
        s = min(1.0, trust / length)
        trial = clip(u, step, s, box)
        d = (trial[0] - u[0], trial[1] - u[1], trial[2] - u[2])
        model = _linear(r, (q0, q1, q2), d)
        fall = f - _dot(model, model)
        if (
            (max(abs(d[0]), abs(d[1]), abs(d[2])) < U_TOLERANCE and fall < VANISHING * f)
            or (trusted and fall <= PROGRESS * f)
            or (s == 1.0 and fall <= SETTLED * (2.0 * np.sqrt(f) - SETTLED) and _inside(t, u, d, w, box))
        ):
            break  # converged: a model that was right, or is exact in F, promises no progress
        accepted, expanding, tries, searching = False, False, 0, True
        best = (u, f, r, M, J, t, F, v, w)
    return u, f, F


@nb.njit(cache=True, inline="always", error_model="numpy")
def escape(u, f, F, pixel, grid, XYZ, box, iterations):
    """From the optimum (u, E², F(u)) of ``gauss_newton``, its run from the escape probe of the first cell
    while that improves: (u, E², F(u)). Inlined at its one call site: a call passes every array's fields."""
    nodes, counts = grid[0], grid[2]
    for _ in range(RESTARTS):
        escaped = False
        for a in range(3):
            if counts[a] > 2 and u[a] < nodes[a, 1]:
                p = (nodes[0, 2] if a == 0 else u[0], nodes[1, 2] if a == 1 else u[1], nodes[2, 2] if a == 2 else u[2])
                if objective_at(p, pixel, grid, XYZ, f) < f:
                    u, f, F = gauss_newton(p, pixel, grid, XYZ, box, iterations)
                    escaped = True
                    break
        if not escaped:
            break
    return u, f, F


@nb.njit(cache=True, inline="always", error_model="numpy")
def _similar(pixel, previous, white_Y):
    """Whether ``pixel`` is a smooth continuation of ``previous`` (same material and colour, close geometry)."""
    g, amb, des = pixel[0], pixel[1], pixel[2]
    g_p, amb_p, des_p = previous[0], previous[1], previous[2]
    return (
        abs(g - g_p) <= SIMILAR_G * g_p
        and max(abs(amb[0] - amb_p[0]), abs(amb[1] - amb_p[1]), abs(amb[2] - amb_p[2])) <= SIMILAR_AMBIENT * white_Y
        and (des[0] - des_p[0]) ** 2 + (des[1] - des_p[1]) ** 2 + (des[2] - des_p[2]) ** 2 <= SIMILAR_LAB**2
    )


@nb.njit(cache=True, error_model="numpy", fastmath=FAST_ARITHMETIC, **NO_REFCOUNTS)
def _nearest_block(b, pixels, metric, grid, XYZ, box, k, boundary, starts, inner, iterations, out):
    """Rows b·BLOCK … of ``nearest_kernel``, in order (a function of its own: parfors does not
    take the inlined maths). pixels = (targets, g, ambient, Lab_des, XYZ_n) and out = (u_out,
    XYZ_out, de_out), the rest as ``nearest_kernel`` (flat tuples: parfors takes no nested ones)."""
    targets, g, ambient, Lab_des, XYZ_n = pixels
    u_out, XYZ_out, de_out = out
    inv_white = (1.0 / XYZ_n[0], 1.0 / XYZ_n[1], 1.0 / XYZ_n[2])
    lowest = (box[0, 0], box[0, 1], box[0, 2])
    u = lowest
    F = (0.0, 0.0, 0.0)
    warm, since = False, 0
    previous, _ = pixel_row(b * BLOCK, g, ambient, Lab_des, inv_white, metric)
    n = targets.shape[0]
    q_next = reference_Lab((targets[b * BLOCK, 0], targets[b * BLOCK, 1], targets[b * BLOCK, 2]), k, inv_white)
    j = min(b * BLOCK + 1, n - 1)
    q_after = reference_Lab((targets[j, 0], targets[j, 1], targets[j, 2]), k, inv_white)
    for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
        # candidates two pixels ahead: the table lines of row i + 2, the samples of row i + 1
        q, q_next = q_next, q_after
        if i + 2 < n:
            q_after = reference_Lab((targets[i + 2, 0], targets[i + 2, 1], targets[i + 2, 2]), k, inv_white)
            v = voxel_of(q_after, boundary)
            prefetch(boundary[2], (v[0], v[1], v[2], 0))
            if starts.shape[0] == boundary[2].shape[0]:
                prefetch(starts, (v[0], v[1], v[2], 0))
                prefetch(starts, (v[0], v[1], v[2], 11))
        prefetch_samples(q_next, boundary)
        pixel, ok = pixel_row(i, g, ambient, Lab_des, inv_white, metric)
        if not ok:
            u_out[i, 0] = u_out[i, 1] = u_out[i, 2] = np.nan
            XYZ_out[i, 0] = XYZ_out[i, 1] = XYZ_out[i, 2] = np.nan
            de_out[i] = np.nan
            continue
        similar = warm and _similar(pixel, previous, XYZ_n[1])
        if similar and since < RESCORE:
            u, f, F = gauss_newton(u, pixel, grid, XYZ, box, iterations)
            since += 1
        else:
            # the first run from the previous optimum or the start table, then the candidates against it
            first = u if similar else table_start(q, voxel_of(q, boundary), boundary, starts, box)
            f = np.inf
            if np.isfinite(first[0]):
                u, f, F = gauss_newton(first, pixel, grid, XYZ, box, iterations)
            if not f <= EXACT:  # an exact inversion is the global optimum: no other basin is lower
                start, f_c = best_candidate(q, pixel, boundary, lowest, f)
                if inner[2].shape[3]:  # ΔE00's interior candidates (none for ΔE*ab: no call)
                    start, f_c = best_candidate(q, pixel, inner, start, f_c)
                if f_c < f:
                    u, f, F = gauss_newton(start, pixel, grid, XYZ, box, iterations)
                u, f, F = escape(u, f, F, pixel, grid, XYZ, box, iterations)
            since = 1
        previous, warm = pixel, True
        u_out[i, 0], u_out[i, 1], u_out[i, 2] = u
        XYZ_out[i, 0], XYZ_out[i, 1], XYZ_out[i, 2] = F
        de_out[i] = np.sqrt(f)


@nb.njit(parallel=True, cache=True, error_model="numpy")
def nearest_kernel(
    targets,
    g,
    ambient,
    Lab_des,
    XYZ_n,
    metric,
    grid,
    XYZ,
    box,
    k,
    boundary,
    starts,
    inner,
    iterations,
    u_out,
    XYZ_out,
    de_out,
):
    """Eq. 14 for every pixel, in parallel over blocks of BLOCK consecutive rows.

    targets : (n, 3) LUT-space targets (eq. 15), for the candidate look-up only
    g (n,), ambient (n, 3) cd/m², Lab_des (n, 3), XYZ_n (3,) cd/m², metric 0 | 1
    grid, XYZ : the LUT (gamut_model); box : (2, 3) lowest and highest node
    k : Lab scale of the reference Lab (``reference_Lab``)
    boundary, inner : candidate tables (``lookup.best_candidate``); ``inner`` with K = 0 for none
    starts : (R, R, R, 12) float32 start table on ``boundary``'s voxels (``lookup.table_start``); another R for none
    iterations : Gauss-Newton iterations at most per run
    u_out : (n, 3) node coordinates; XYZ_out : (n, 3) F(u); de_out : (n,) ΔE there;
    NaN for unusable pixels
    """
    pixels = (targets, g, ambient, Lab_des, XYZ_n)
    out = (u_out, XYZ_out, de_out)
    for b in nb.prange((targets.shape[0] + BLOCK - 1) // BLOCK):
        # int64: prange's index is uint64 where it runs in parallel, int64 elsewhere (two compiles)
        _nearest_block(np.int64(b), pixels, metric, grid, XYZ, box, k, boundary, starts, inner, iterations, out)
