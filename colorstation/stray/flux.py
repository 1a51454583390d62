"""Projector light falling on the patches: the direct irradiance that bounces.

Each projector pixel sends the radiant intensity L_c(I, λ) (eq. 3's lens
radiance, W sr⁻¹ nm⁻¹ per unit reflectance) into its solid angle
Ω = cos³θ / (f_x f_y) (θ off the optical axis, pinhole); its flux lands on
the patch its ray hits. A patch's irradiance is the flux it receives over
its area — the same average of ``L_c · cos / d²`` as integrating eq. 4 over
the patch, without needing the pixel footprints. Pixels are taken every
``stride`` in u and v, each standing for ``stride²`` pixels.
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.stray.patches import Patches, patch_of_hits

# Pixels taken per patch and direction at least: a patch is hit by ~(h / footprint)² pixels.
SAMPLES_PER_PATCH = 12


@numba.njit(cache=True)
def _cell(nodes, x):
    """Cell index and weight of x in increasing nodes (clamped)."""
    m = nodes.shape[0]
    if x <= nodes[0]:
        return 0, 0.0
    if x >= nodes[m - 1]:
        return m - 2, 1.0
    k = np.searchsorted(nodes, x) - 1
    return k, (x - nodes[k]) / (nodes[k + 1] - nodes[k])


@numba.njit(cache=True)
def accumulate_flux(u, weight, patch, n0, n1, n2, L_c, out):
    """out[patch] += weight · L_c(u) (trilinear in the linear-light node space).

    u : (n, 3) linear-light coordinates of the drive values; weight : (n,)
    solid angle per sample (sr); patch : (n,) int64; n0, n1, n2 : node
    coordinates per channel; L_c : (N_r, N_g, N_b, n_λ); out : (P, n_λ).
    """
    n_lambda = L_c.shape[3]
    for s in range(u.shape[0]):
        i, fi = _cell(n0, u[s, 0])
        j, fj = _cell(n1, u[s, 1])
        k, fk = _cell(n2, u[s, 2])
        p = patch[s]
        for a in range(2):
            wa = fi if a else 1.0 - fi
            for b in range(2):
                wb = fj if b else 1.0 - fj
                for c in range(2):
                    w = weight[s] * wa * wb * (fk if c else 1.0 - fk)
                    if w == 0.0:
                        continue
                    for lam in range(n_lambda):
                        out[p, lam] += w * L_c[i + a, j + b, k + c, lam]


def accumulate_flux_reference(u, weight, patch, n0, n1, n2, L_c, out):
    """numpy reference of :func:`accumulate_flux` (scipy's regular-grid interpolation)."""
    from scipy.interpolate import RegularGridInterpolator

    clipped = np.column_stack([np.clip(u[:, c], nodes[0], nodes[-1]) for c, nodes in enumerate((n0, n1, n2))])
    L = RegularGridInterpolator((n0, n1, n2), L_c)(clipped)
    np.add.at(out, patch, weight[:, None] * L)


def stride_for(patches: Patches, geometry, intr) -> int:
    """Every how many pixels a sample is taken so each patch still gets ~SAMPLES_PER_PATCH² of them."""
    if geometry.index.size == 0:
        return 1
    footprint = float(np.median(geometry.distance)) / intr.fx
    return max(1, int(patches.h / footprint / SAMPLES_PER_PATCH))


def patch_irradiance(patches: Patches, luts, geometry, intr, drive, stride: int = 1) -> np.ndarray:
    """Irradiance (P, n_λ) W m⁻² nm⁻¹ (scene units) that one projector image puts on each patch.

    luts : the projector's ProjectorLUTs; geometry : its PixelGeometry (with
    ``face``); intr : the intrinsics it was cast with; drive : (H·W, 3) or
    (h, w, 3) drive values 0…1 (NaN off the object), or None for black.
    """
    out = np.zeros((patches.n_patches, luts.L_c.shape[3]))
    rows = np.arange(geometry.index.size)
    if stride > 1:
        v, u = np.divmod(geometry.index, geometry.width)
        rows = np.flatnonzero((u % stride == 0) & (v % stride == 0))
    if rows.size == 0:
        return out
    pix = geometry.index[rows]
    v, u = np.divmod(pix, geometry.width)
    x = (u - intr.cx) / intr.fx
    y = (v - intr.cy) / intr.fy
    omega = (1.0 + x * x + y * y) ** -1.5 / (intr.fx * intr.fy) * stride**2
    if drive is None:
        lin = np.tile(luts.linear(np.zeros((1, 3)))[0], (rows.size, 1))
    else:
        d = np.asarray(drive, dtype=np.float64).reshape(-1, 3)[pix]
        lin = luts.linear(np.nan_to_num(d, nan=0.0))
    patch = patch_of_hits(
        geometry.face[rows], geometry.point[rows], patches.frames, patches.level, patches.patch_offset
    )
    n0, n1, n2 = (np.ascontiguousarray(a, dtype=np.float64) for a in luts.curves.u_nodes)
    accumulate_flux(np.ascontiguousarray(lin), omega, patch, n0, n1, n2, np.ascontiguousarray(luts.L_c), out)
    return out / patches.area[:, None]
