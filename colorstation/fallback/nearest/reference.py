"""The independent reference of the nearest fallback: a brute force on colour-science's Lab and ΔE.

The search kernels (kernels.py: candidate scoring, projected Gauss-Newton,
escape probes) have no step-by-step copy here. Their reference is
``brute_force_numpy``, which assumes nothing about where the optimum lies:
it scores a dense grid of the whole node box and polishes the best sample
by a pattern search over its 26 neighbours, taking L*a*b* and ΔE from
colour-science. It is also the "numpy" backend of
:func:`colorstation.fallback.nearest.search.nearest` (slow and honest).
``forward_jacobian`` checks model.py's against invert.forward and
``spread_numpy`` is scan.spread_kernel's reference.
"""

from __future__ import annotations

import numpy as np

from colorstation.colorimetry import XYZ_to_Lab, delta_E
from colorstation.fallback.nearest.scan import POLISH_FLOOR
from colorstation.vocabulary import DELTA_E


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


def _usable(g, ambient, Lab_des):
    return np.isfinite(g) & (g > 0) & np.all(np.isfinite(ambient), axis=1) & np.all(np.isfinite(Lab_des), axis=1)


def brute_force_numpy(grid_u, grid_XYZ, g, ambient, Lab_des, XYZ_n, metric, grid, XYZ, box, step, u_out, de_out):
    """Reference of ``gamut_scan.brute_force_kernel`` on colour-science's Lab and ΔE."""
    method = DELTA_E.names[metric]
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
