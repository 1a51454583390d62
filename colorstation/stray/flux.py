"""Projector light falling on the patches: the direct irradiance that bounces.

Each patch is lit at its centroid: a projector of lens radiant intensity
L_c(I, λ) (eq. 3, W sr⁻¹ nm⁻¹ per unit reflectance) puts
``E(λ) = L_c(I, λ) · cos θ / d²`` on it (the irradiance inside eq. 4), with
I the drive the solve gives the centroid itself. The patches are what the
radiosity resolves (shadows and light to ``h``), so one sample each is the
midpoint rule of their mean irradiance; the drive images vary far more slowly.

:func:`patch_view` is the pose-dependent part (which patches a projector
sees, from where: one visibility ray per patch); the solve at the centroids
(a sparse image of the patches, :class:`PatchView`) replaces a coarse image
of the whole frame in the fixed point (compensation.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from colorstation.geometry.camera import project_points
from colorstation.solve.pixels import PixelGeometry
from colorstation.stray.formfactors import RAY_OFFSET
from colorstation.stray.patches import Patches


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
    geometric factor per sample (cos θ / d², m⁻²); patch : (n,) int64; n0, n1,
    n2 : node coordinates per channel; L_c : (N_r, N_g, N_b, n_λ); out : (P, n_λ).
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


@dataclass(frozen=True)
class PatchView:
    """The patches one projector pose lights, as sparse images to solve.

    patch : (n,) int64 the lit patches; weight : (n,) cos θ / d² (m⁻²) of each;
    passes : PixelGeometry per pass over rows ``rows[i]`` of ``patch``: the
    centroids as hits of a coarse image of the projector (its pixel indices
    place the falloff); centroids that share a pixel go to separate passes,
    since a frame holds one drive per pixel.
    """

    patch: np.ndarray
    weight: np.ndarray
    passes: tuple
    rows: tuple

    def drive(self, frames) -> np.ndarray:
        """(n, 3) drive values of the lit patches from the solved frames of :attr:`passes` (NaN → 0)."""
        out = np.zeros((self.patch.size, 3))
        for geometry, rows, frame in zip(self.passes, self.rows, frames):
            out[rows] = frame.rgb.reshape(-1, 3)[geometry.index]
        return np.nan_to_num(out, nan=0.0)


def _ranks(pixel: np.ndarray) -> np.ndarray:
    """(n,) how many earlier entries share each entry's pixel."""
    order = np.argsort(pixel, kind="stable")
    sorted_pixel = pixel[order]
    start = np.r_[True, sorted_pixel[1:] != sorted_pixel[:-1]]
    first = np.maximum.accumulate(np.where(start, np.arange(pixel.size), 0))
    rank = np.empty(pixel.size, dtype=np.int64)
    rank[order] = np.arange(pixel.size) - first
    return rank


def patch_view(patches: Patches, patch_material: np.ndarray, caster, intr, pose) -> PatchView:
    """Which patches a projector at ``pose`` (intrinsics ``intr``, a coarse image) lights, and how.

    patch_material : (P,) int64 material of each patch (−1: none; such patches
    reflect nothing and are left out). A patch is lit when its lit side faces
    the projector, its centroid falls in the image and the ray to it is free.
    """
    c = patches.centroid
    to_eye = pose.position[None, :] - c
    d = np.linalg.norm(to_eye, axis=1)
    cos = np.einsum("ij,ij->i", patches.normal, to_eye) / d
    uv, _ = project_points(intr, pose, c)
    with np.errstate(invalid="ignore"):
        u, v = np.round(uv[:, 0]), np.round(uv[:, 1])
        ok = (cos > 0) & (patch_material >= 0) & (u >= 0) & (u < intr.width) & (v >= 0) & (v < intr.height)
    cand = np.flatnonzero(ok)
    if cand.size:
        hits = caster.cast(np.tile(pose.position, (cand.size, 1)), -to_eye[cand] / d[cand, None])
        cand = cand[hits.distance >= d[cand] - RAY_OFFSET * patches.h]
    pixel = (v[cand] * intr.width + u[cand]).astype(np.int64)
    rank = _ranks(pixel)
    passes, rows = [], []
    for r in range(int(rank.max()) + 1 if cand.size else 0):
        sel = np.flatnonzero(rank == r)
        sel = sel[np.argsort(patch_material[cand[sel]], kind="stable")]
        p = cand[sel]
        passes.append(
            PixelGeometry(
                intr.width,
                intr.height,
                pixel[sel],
                patch_material[p].astype(np.int64),
                d[p],
                cos[p],
                patches.normal[p],
                patches.centroid[p],
                np.zeros(0, dtype=np.int64),
                0.0,
                pose,
                patches.patch_face[p],
            )
        )
        rows.append(sel)
    return PatchView(cand, cos[cand] / d[cand] ** 2, tuple(passes), tuple(rows))


def patch_irradiance(view: PatchView, luts, drive, n_patches: int) -> np.ndarray:
    """Irradiance (P, n_λ) W m⁻² nm⁻¹ (scene units) one projector puts on each patch (eq. 4 at the centroids).

    luts : the projector's ProjectorLUTs; drive : (n, 3) drive values 0…1 of
    ``view.patch``, or None for black.
    """
    out = np.zeros((n_patches, luts.L_c.shape[3]))
    if view.patch.size == 0:
        return out
    d = np.zeros((view.patch.size, 3)) if drive is None else drive
    lin = np.ascontiguousarray(luts.linear(d), dtype=np.float64)
    n0, n1, n2 = (np.ascontiguousarray(a, dtype=np.float64) for a in luts.curves.u_nodes)
    accumulate_flux(lin, view.weight, view.patch, n0, n1, n2, np.ascontiguousarray(luts.L_c), out)
    return out
