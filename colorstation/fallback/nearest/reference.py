"""Vectorised numpy references of the gamut kernels, with the same signatures.

``nearest_numpy`` (of gamut_kernels.nearest_kernel) runs the kernel's
algorithm step for step over all pixels at once: candidate scoring,
projected Gauss-Newton with the same active set, probes, search loop and
escape rules. ``brute_force_numpy`` (of gamut_scan.brute_force_kernel)
scores the grid and polls the 26 neighbours in the kernel's order but takes
its L*a*b* and ΔE from colour-science, an independent check of the
kernels' maths. ``spread_numpy`` is gamut_scan.spread_kernel.
"""

from __future__ import annotations

import numpy as np

from colorstation.colorimetry import XYZ_to_Lab, delta_E
from colorstation.fallback.nearest.kernels import (
    BLOCK,
    EXPAND,
    EXPANSIONS,
    HALVINGS,
    PROBE,
    PROGRESS,
    RESCORE,
    RESTARTS,
    SIMILAR_AMBIENT,
    SIMILAR_G,
    SIMILAR_LAB,
    TRUST_START,
    TRUSTED,
    U_TOLERANCE,
)
from colorstation.fallback.nearest.lab import FD_STEP, LAB_EPSILON, LAB_KAPPA, residual_CIE2000_numpy
from colorstation.fallback.nearest.scan import POLISH_FLOOR

_KINDS = np.array([[0, 1, 2], [0, 2, 1], [2, 0, 1], [1, 0, 2], [1, 2, 0], [2, 1, 0]])
_STEP = np.eye(3, dtype=bool)


def forward_jacobian(grid, XYZ, u):
    """F (n, 3), dF/du (n, 3, 3) with J[:, :, a] = ∂F/∂u_a, and t (n, 3) of u (n, 3) (gamut_model's)."""
    nodes, inv_width, counts = grid[:3]
    cell = np.empty(u.shape, dtype=np.int64)
    t = np.empty(u.shape)
    for a in range(3):
        n_a = nodes[a, : counts[a]]
        x = np.where(u[:, a] >= n_a[0], np.minimum(u[:, a], n_a[-1]), n_a[0])
        cell[:, a] = np.clip(np.searchsorted(n_a, x, side="right") - 1, 0, counts[a] - 2)
        t[:, a] = np.where(x >= n_a[-1], 1.0, (x - n_a[cell[:, a]]) * inv_width[a, cell[:, a]])
    x, y, z = t.T
    rank = np.stack(
        [(y > x).astype(int) + (z > x), (x >= y).astype(int) + (z > y), (x >= z).astype(int) + (y >= z)], axis=1
    )  # rank of each axis
    axes = np.argsort(rank, axis=1)  # axis at each rank
    rows = np.arange(len(u))
    stride = np.array([3 * counts[1] * counts[2], 3 * counts[2], 3])
    v = [((cell[:, 0] * counts[1] + cell[:, 1]) * counts[2] + cell[:, 2]) * 3]
    for j in range(3):
        v.append(v[-1] + stride[axes[:, j]])
    V = [XYZ[i[:, None] + np.arange(3)] for i in v]
    F = V[0].copy()
    J = np.empty((len(u), 3, 3))
    for j in range(3):
        a = axes[:, j]
        d = V[j + 1] - V[j]
        F += d * t[rows, a][:, None]
        J[rows, :, a] = d * inv_width[a, cell[rows, a]][:, None]
    return F, J, t


def lab_jacobian(X, inv_white):
    """L*a*b* (n, 3) of XYZ (n, 3) and (df_x/dX, df_y/dY, df_z/dZ) (n, 3)."""
    s = X * inv_white
    cube = s > LAB_EPSILON
    c = np.cbrt(np.where(cube, s, 1.0))
    f = np.where(cube, c, LAB_KAPPA * s + 16.0 / 116.0)
    d = np.where(cube, 1.0 / (3.0 * c * c), LAB_KAPPA) * inv_white
    Lab = np.stack([116.0 * f[:, 1] - 16.0, 500.0 * (f[:, 0] - f[:, 1]), 200.0 * (f[:, 1] - f[:, 2])], axis=1)
    return Lab, d


def _residual(Lab, Lab_des, metric):
    return Lab - Lab_des if metric == 0 else residual_CIE2000_numpy(Lab_des, Lab)


def objective(F, g, ambient, Lab_des, inv_white, metric):
    """E² (n,) of LUT-space XYZ F (n, 3) for pixels with g (n,), ambient and Lab_des (n, 3)."""
    Lab, _ = lab_jacobian(g[:, None] * F + ambient, inv_white)
    r = _residual(Lab, Lab_des, metric)
    return np.einsum("ni,ni->n", r, r)


def _evaluate(u, g, ambient, Lab_des, inv_white, metric, grid, XYZ):
    """E², r (n, 3), M = dr/dF (n, 3, 3), J = dF/du (n, 3, 3), t (n, 3) (the kernel's ``_evaluate``)."""
    F, J, t = forward_jacobian(grid, XYZ, u)
    Lab, d = lab_jacobian(g[:, None] * F + ambient, inv_white)
    r = _residual(Lab, Lab_des, metric)
    D = np.zeros((len(u), 3, 3))
    D[:, 0, 1] = 116.0 * g * d[:, 1]
    D[:, 1, 0], D[:, 1, 1] = 500.0 * g * d[:, 0], -500.0 * g * d[:, 1]
    D[:, 2, 1], D[:, 2, 2] = 200.0 * g * d[:, 1], -200.0 * g * d[:, 2]
    if metric == 0:
        M = D
    else:
        G = np.stack(
            [(residual_CIE2000_numpy(Lab_des, Lab + FD_STEP * np.eye(3)[b]) - r) / FD_STEP for b in range(3)], axis=2
        )
        M = G @ D
    return np.einsum("ni,ni->n", r, r), r, M, J, t


def _clip(u, d, s, box):
    return np.clip(u + s[:, None] * d, box[0], box[1])


def _columns(u, J, t, box, grid, XYZ):
    """dF/du (n, 3, 3), one-sided into the box on a bound with a tie (the kernel's ``_column``)."""
    cols = J.copy()
    for a in range(3):
        on = ~((u[:, a] > box[0, a]) & (u[:, a] < box[1, a]))
        tie = np.any((t == t[:, a : a + 1]) & ~_STEP[a], axis=1)
        probe = np.flatnonzero(on & tie)
        if probe.size:
            p = u[probe].copy()
            p[:, a] += np.where(u[probe, a] <= box[0, a], PROBE, -PROBE)
            cols[probe, :, a] = forward_jacobian(grid, XYZ, p)[1][:, :, a]
    return cols


def _solve3(A, b):
    """The kernel's Cramer solve, (n, 3, 3) and (n, 3) -> (n, 3); 0 where singular."""
    cof = np.stack([np.cross(A[:, 1], A[:, 2]), np.cross(A[:, 2], A[:, 0]), np.cross(A[:, 0], A[:, 1])], axis=2)
    det = np.einsum("ni,ni->n", A[:, 0], cof[:, :, 0])
    ok = np.abs(det) > 1e-14 * np.abs(A[:, 0, 0] * A[:, 1, 1] * A[:, 2, 2])
    x = np.einsum("nij,nj->ni", cof, b) / np.where(ok, det, 1.0)[:, None]
    return np.where(ok[:, None], x, 0.0)


def gauss_newton(u, pix, grid, XYZ, box, iterations):
    """Vectorised ``gamut_kernels.gauss_newton``: (u (n, 3), E² (n,))."""
    f, r, M, J, t = _evaluate(u, *pix, grid, XYZ)
    u, trust, trusted = u.copy(), np.full(len(u), TRUST_START), np.zeros(len(u), dtype=bool)
    live = np.arange(len(u))
    for _ in range(iterations):
        if not live.size:
            break
        ul, fl, rl = u[live], f[live], r[live]
        q = M[live] @ _columns(ul, J[live], t[live], box, grid, XYZ)  # (m, 3 residuals, 3 axes)
        grad = np.einsum("nij,ni->nj", q, rl)
        free = ~(((ul <= box[0]) & (grad > 0)) | ((ul >= box[1]) & (grad < 0)))
        A = np.einsum("nki,nkj->nij", q, q) * (free[:, :, None] & free[:, None, :])
        A[:, _STEP] = np.where(free, A[:, _STEP], 1.0)
        step = _solve3(A, np.where(free, -grad, 0.0))
        length = np.abs(step).max(axis=1)
        s = np.minimum(1.0, trust[live] / np.where(length > 0, length, 1.0))
        d = _clip(ul, step, s, box) - ul
        model = rl + np.einsum("nij,nj->ni", q, d)
        go = (
            (length > 0)
            & (np.abs(d).max(axis=1) >= U_TOLERANCE)
            & ~(trusted[live] & (fl - np.einsum("ni,ni->n", model, model) <= PROGRESS * fl))
        )
        best = [ul.copy(), fl.copy(), rl.copy(), M[live].copy(), J[live].copy(), t[live].copy()]
        accepted = np.zeros(live.size, dtype=bool)
        expanding = np.zeros(live.size, dtype=bool)
        halvings = np.zeros(live.size, dtype=int)
        doublings = np.zeros(live.size, dtype=int)
        search = np.flatnonzero(go)
        while search.size:
            trial = _clip(ul[search], step[search], s[search], box)
            ev = _evaluate(trial, *(p[live[search]] for p in pix[:3]), *pix[3:], grid, XYZ)
            better = ev[0] < best[1][search]
            won = search[better]
            for arr, val in zip(best, (trial,) + ev):
                arr[won] = val[better]
            first = won[~accepted[won]]
            if first.size:
                d = best[0][first] - ul[first]
                model = rl[first] + np.einsum("nij,nj->ni", q[first], d)
                predicted = fl[first] - np.einsum("ni,ni->n", model, model)
                expanding[first] = fl[first] - best[1][first] > EXPAND * predicted
                trusted[live[first]] = np.abs(fl[first] - best[1][first] - predicted) <= TRUSTED * predicted
                accepted[first] = True
            grow = won[expanding[won] & (doublings[won] < EXPANSIONS)]
            s[grow] *= 2.0
            doublings[grow] += 1
            lost = search[~better & ~accepted[search]]
            halvings[lost] += 1
            s[lost] *= 0.5
            search = np.concatenate([grow, lost[halvings[lost] < HALVINGS]])
        moved = np.abs(best[0] - ul).max(axis=1)
        progress = fl - best[1]
        idx = live[accepted]
        for arr, val in zip((u, f, r, M, J, t), best):
            arr[idx] = val[accepted]
        trust[idx] = np.minimum(1.0, 2.0 * np.maximum(moved[accepted], trust[idx]))
        done = ~accepted | (moved < U_TOLERANCE) | (progress <= PROGRESS * best[1])
        live = live[~done]
    return u, f


def refine(u, pix, grid, XYZ, box, iterations):
    """Vectorised ``gamut_kernels.refine``: Gauss-Newton, then the first-cell escape probes."""
    nodes, counts = grid[0], grid[2]
    u, f = gauss_newton(u, pix, grid, XYZ, box, iterations)
    live = np.arange(len(u))
    for _ in range(RESTARTS):
        start = u[live].copy()
        escaped = np.zeros(live.size, dtype=bool)
        for a in range(3):
            if counts[a] <= 2:
                continue
            cand = np.flatnonzero(~escaped & (u[live, a] < nodes[a, 1]))
            p = u[live[cand]].copy()
            p[:, a] = nodes[a, 2]
            f_p = objective(forward_jacobian(grid, XYZ, p)[0], *(x[live[cand]] for x in pix[:3]), *pix[3:])
            better = f_p < f[live[cand]]
            start[cand[better]] = p[better]
            escaped[cand[better]] = True
        live = live[escaped]
        if not live.size:
            break
        u[live], f[live] = gauss_newton(
            start[escaped], tuple(x[live] for x in pix[:3]) + pix[3:], grid, XYZ, box, iterations
        )
    return u, f


def _scored(q, pix, candidates):
    """(u (m, 3), E² (m,)) of the best candidate in each q's voxel; E² = inf where none are listed."""
    lo, scale, table, sample_u, sample_XYZ = candidates
    R = np.array(table.shape[:3])
    with np.errstate(invalid="ignore"):
        v = np.clip((q - lo) * scale, 0.0, R - 1.0)
    v = np.where(np.isfinite(v), v, 0.0).astype(np.int64)
    cand = table[v[:, 0], v[:, 1], v[:, 2]]  # (m, K)
    K = cand.shape[1]
    if K == 0:
        return np.zeros((len(q), 3)), np.full(len(q), np.inf)
    scores = objective(
        sample_XYZ[cand].reshape(-1, 3),
        np.repeat(pix[0], K),
        np.repeat(pix[1], K, axis=0),
        np.repeat(pix[2], K, axis=0),
        *pix[3:],
    ).reshape(-1, K)
    j = np.argmin(scores, axis=1)
    rows = np.arange(len(q))
    return sample_u[cand[rows, j]], scores[rows, j]


def _usable(g, ambient, Lab_des):
    return np.isfinite(g) & (g > 0) & np.all(np.isfinite(ambient), axis=1) & np.all(np.isfinite(Lab_des), axis=1)


def nearest_numpy(
    targets, g, ambient, Lab_des, XYZ_n, metric, grid, XYZ, box, k, boundary, inner, iterations, u_out, XYZ_out, de_out
):
    """Reference of ``gamut_kernels.nearest_kernel`` (same arguments, same outputs).

    Row j of every block at once, j = 0 … BLOCK − 1, so that each row sees its
    block's previous usable row as the kernel does.
    """
    inv_white = 1.0 / XYZ_n
    ok = _usable(g, ambient, Lab_des)
    u_out[~ok], XYZ_out[~ok], de_out[~ok] = np.nan, np.nan, np.nan
    blocks = (len(targets) + BLOCK - 1) // BLOCK
    u_prev, g_prev = np.zeros((blocks, 3)), np.ones(blocks)
    amb_prev, des_prev = np.zeros((blocks, 3)), np.zeros((blocks, 3))
    warm, since = np.zeros(blocks, dtype=bool), np.zeros(blocks, dtype=int)
    for j in range(BLOCK):
        rows = np.arange(blocks) * BLOCK + j
        live = np.flatnonzero(rows < len(targets))
        live = live[ok[rows[live]]]
        if not live.size:
            continue
        r = rows[live]
        similar = (
            warm[live]
            & (np.abs(g[r] - g_prev[live]) <= SIMILAR_G * g_prev[live])
            & (np.abs(ambient[r] - amb_prev[live]).max(axis=1) <= SIMILAR_AMBIENT * XYZ_n[1])
            & (np.sum((Lab_des[r] - des_prev[live]) ** 2, axis=1) <= SIMILAR_LAB**2)
        )
        follow = similar & (since[live] < RESCORE)
        u, f = np.empty((live.size, 3)), np.empty(live.size)
        for rule, cold in ((follow, False), (~follow, True)):
            sel = np.flatnonzero(rule)
            if not sel.size:
                continue
            rr, bb = r[sel], live[sel]
            pix = (g[rr], ambient[rr], Lab_des[rr], inv_white, metric)
            if not cold:
                u[sel], f[sel] = gauss_newton(u_prev[bb], pix, grid, XYZ, box, iterations)
                continue
            q, _ = lab_jacobian(k * targets[rr], inv_white)
            start, f0 = _scored(q, pix, boundary)
            u_in, f_in = _scored(q, pix, inner)
            better = f_in < f0
            start[better], f0[better] = u_in[better], f_in[better]
            f_prev = np.where(similar[sel], objective(forward_jacobian(grid, XYZ, u_prev[bb])[0], *pix), np.inf)
            start[f_prev < f0] = u_prev[bb][f_prev < f0]
            u[sel], f[sel] = refine(start, pix, grid, XYZ, box, iterations)
        since[live] = np.where(follow, since[live] + 1, 1)
        u_prev[live], g_prev[live], amb_prev[live], des_prev[live] = u, g[r], ambient[r], Lab_des[r]
        warm[live] = True
        u_out[r], XYZ_out[r], de_out[r] = u, forward_jacobian(grid, XYZ, u)[0], np.sqrt(f)


def brute_force_numpy(grid_u, grid_XYZ, g, ambient, Lab_des, XYZ_n, metric, grid, XYZ, box, step, u_out, de_out):
    """Reference of ``gamut_scan.brute_force_kernel`` on colour-science's Lab and ΔE."""
    method = "CIE 1976" if metric == 0 else "CIE 2000"
    chunk = 64

    def score(F, rows):
        return delta_E(XYZ_to_Lab(g[rows, None] * F + ambient[rows], XYZ_n), Lab_des[rows], method)

    ok = _usable(g, ambient, Lab_des)
    u_out[~ok], de_out[~ok] = np.nan, np.nan
    for s in range(0, len(g), chunk):
        rows = np.arange(s, min(s + chunk, len(g)))
        rows = rows[ok[rows]]
        de = (
            np.stack([delta_E(XYZ_to_Lab(g[i] * grid_XYZ + ambient[i], XYZ_n), Lab_des[i], method) for i in rows])
            if rows.size
            else np.zeros((0, len(grid_u)))
        )
        pick = np.argmin(de, axis=1)
        u, e = grid_u[pick].copy(), de[np.arange(rows.size), pick]
        h = np.full(rows.size, float(step))
        live = np.arange(rows.size)
        while live.size:
            improved = np.zeros(live.size, dtype=bool)
            for d in range(27):
                if d == 13:
                    continue
                o = np.array([d // 9 - 1.0, (d // 3) % 3 - 1.0, d % 3 - 1.0])
                trial = np.clip(u[live] + h[live, None] * o, box[0], box[1])
                e_t = score(forward_jacobian(grid, XYZ, trial)[0], rows[live])
                better = e_t < e[live]
                u[live[better]], e[live[better]] = trial[better], e_t[better]
                improved |= better
            h[live[~improved]] *= 0.5
            live = live[h[live] > POLISH_FLOOR]
        u_out[rows], de_out[rows] = u, e


def spread_numpy(centres, points, sample_u, coarse, nearest, distance, slack, reach, out):
    """Reference of ``gamut_scan.spread_kernel`` (same arguments, fills ``out``)."""
    near = nearest.shape[1]
    out[:, :near] = nearest
    coarse_u = sample_u[coarse]
    d = np.linalg.norm(centres[:, None] - points[coarse][None], axis=2)  # (V, c)
    limit = np.maximum(d.min(axis=1), (1.0 + slack) * distance[:, 0]) + reach
    spread = np.min(
        [np.linalg.norm(coarse_u[None] - sample_u[nearest[:, j]][:, None], axis=2) for j in range(near)], axis=0
    )
    spread[d > limit[:, None]] = -1.0
    rows = np.arange(len(centres))
    for j in range(near, out.shape[1]):
        pick = np.argmax(spread, axis=1)
        out[:, j] = np.where(spread[rows, pick] > 0, coarse[pick], nearest[:, 0])
        gap = np.linalg.norm(coarse_u[None] - coarse_u[pick][:, None], axis=2)
        spread = np.where(spread < 0, spread, np.minimum(spread, gap))
