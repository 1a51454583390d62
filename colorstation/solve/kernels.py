"""Fused per-pixel loops of a frame solve (numba), with numpy references.

The frame's arithmetic is simple but runs over ~10⁶ pixels; numpy spends
most of the time allocating temporaries. These kernels do each step in one
pass. ``*_reference`` functions are the plain numpy versions (same
signatures) that the tests compare against.
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.fallback.nearest.model import lab_jacobian
from colorstation.invert.compile_options import NO_REFCOUNTS


@numba.njit(parallel=True, cache=True)
def transported_targets_kernel(distance, cos_incidence, normal, up, floor_ratio, ambient_k, XYZ_des):
    """Eq. 15–16 and the contract's ambient model for one material's pixels.

    Parameters
    ----------
    distance, cos_incidence : (n,) d_q (scene units), −r_qᵀ n_q
    normal : (n, 3) unit normals; up : (3,) unit; floor_ratio : float
    ambient_k : (3,) XYZ of the material under E_up (cd/m²)
    XYZ_des : (3,) desired XYZ (cd/m²)

    Returns
    -------
    targets : (n, 3) (XYZ_des − XYZ_amb) / g in LUT_k space
    g : (n,) form factor cos / (π d²)
    ambient : (n, 3) XYZ_amb(q) = E(n)-weight · ambient_k
    """
    n = distance.shape[0]
    targets = np.empty((n, 3))
    g = np.empty(n)
    ambient = np.empty((n, 3))
    for i in numba.prange(n):
        c = normal[i, 0] * up[0] + normal[i, 1] * up[1] + normal[i, 2] * up[2]
        w = 0.5 * (1.0 + c) + floor_ratio * 0.5 * (1.0 - c)
        gi = cos_incidence[i] / (np.pi * distance[i] * distance[i])
        g[i] = gi
        for j in range(3):
            a = w * ambient_k[j]
            ambient[i, j] = a
            targets[i, j] = (XYZ_des[j] - a) / gi
    return targets, g, ambient


def transported_targets_reference(distance, cos_incidence, normal, up, floor_ratio, ambient_k, XYZ_des):
    """numpy reference of :func:`transported_targets_kernel`, from colorstation.lut.transport."""
    from colorstation.lut.transport import form_factor, transported_targets
    from colorstation.scene.model import ambient_weight

    w = ambient_weight(normal, up, floor_ratio)
    g = form_factor(distance, cos_incidence)
    ambient = w[:, None] * ambient_k
    return transported_targets(np.broadcast_to(XYZ_des, ambient.shape), ambient, g), g, ambient


@numba.njit(parallel=True, cache=True)
def add_stray_kernel(targets, g, ambient, extra):
    """Stray light as part of the ambient (eq. 15), in place: ambient += extra, targets −= extra / g.

    targets, ambient : (n, 3) from :func:`transported_targets_kernel` (changed in place);
    g : (n,) its form factors; extra : (n, 3) cd/m² (interreflection, other projectors' black).
    """
    for i in numba.prange(targets.shape[0]):
        for j in range(3):
            ambient[i, j] += extra[i, j]
            targets[i, j] -= extra[i, j] / g[i]


def add_stray_reference(targets, g, ambient, extra):
    """numpy reference of :func:`add_stray_kernel`."""
    ambient += extra
    targets -= extra / g[:, None]


@numba.njit(parallel=True, cache=True)
def scatter_group(
    index, drive, found, Lab_des, rgb, mask, delta_E, desired_Lab, achieved_Lab, in_gamut_class, fallback_class
):
    """Write one material's results into the flat frame arrays in one pass.

    index : (n,) flat pixel indices; drive : (n, 3); found : (n,) bool;
    Lab_des : (3,) the material's desired Lab. Frame arrays are flat
    (H·W, …) float32/uint8. Every pixel gets achieved = desired and ΔE = 0
    here, which is true only of the LUT method's in-gamut pixels (exact
    inversion through LUT_k); the caller overwrites every other pixel with
    its prediction (:func:`predict_on_object`).
    """
    for i in numba.prange(index.shape[0]):
        p = index[i]
        for j in range(3):
            d = drive[i, j]
            rgb[p, j] = 0.0 if d < 0.0 else (1.0 if d > 1.0 else d)
            desired_Lab[p, j] = Lab_des[j]
            achieved_Lab[p, j] = Lab_des[j]
        mask[p] = in_gamut_class if found[i] else fallback_class
        delta_E[p] = 0.0


_MISSED, _OCCLUDED = -2, -1


@numba.njit(cache=True, inline="always")
def _hit_material(face, face_material, cos_incidence, p):
    """Material of the hit of pixel p when it is compensable (as in compact_hits), else _OCCLUDED or _MISSED."""
    f = face[p]
    if f < 0:
        return _MISSED
    k = face_material[f]
    return k if k >= 0 and cos_incidence[p] > 0 else _OCCLUDED


@numba.njit(cache=True)
def compact_hits(face, face_material, cos_incidence, n_materials):
    """Flat indices of compensable hits, sorted (stably) by material — a counting sort.

    face : (N,) int64 hit face or −1; face_material : (F,) int64 material or −1;
    cos_incidence : (N,). A pixel is compensable when it hits a face of a
    material from the front (cos > 0); a hit on a face of no material occludes.

    Returns
    -------
    index : (n,) int64 sorted by material; occluded : (m,) int64
    """
    N = face.shape[0]
    counts = np.zeros(n_materials + 1, np.int64)
    n_occluded = 0
    for p in range(N):
        k = _hit_material(face, face_material, cos_incidence, p)
        if k >= 0:
            counts[k + 1] += 1
        elif k == _OCCLUDED:
            n_occluded += 1
    for k in range(n_materials):
        counts[k + 1] += counts[k]
    index = np.empty(counts[n_materials], np.int64)
    occluded = np.empty(n_occluded, np.int64)
    fill = counts[:n_materials].copy()
    j = 0
    for p in range(N):
        k = _hit_material(face, face_material, cos_incidence, p)
        if k >= 0:
            index[fill[k]] = p
            fill[k] += 1
        elif k == _OCCLUDED:
            occluded[j] = p
            j += 1
    return index, occluded


def compact_hits_reference(face, face_material, cos_incidence, n_materials):
    """numpy reference of :func:`compact_hits`."""
    hit = face >= 0
    material = np.where(hit, face_material[np.where(hit, face, 0)], -1)
    ok = hit & (material >= 0) & (cos_incidence > 0)
    index = np.flatnonzero(ok)
    return index[np.argsort(material[index], kind="stable")], np.flatnonzero(hit & ~ok)


@numba.njit(parallel=True, cache=True)
def gather_hits(index, face, face_material, distance, cos_incidence, normal, point):
    """The per-hit arrays of the compensable pixels ``index`` (n,), from whole-frame hits, in one pass.

    face (N,) int64, distance (N,), cos_incidence (N,), normal (N, 3), point
    (N, 3) are the frame's Hits; face_material (F,) int64.

    Returns material (n,) int64, distance (n,), cos_incidence (n,), normal (n, 3), point (n, 3).
    """
    n = index.shape[0]
    material = np.empty(n, np.int64)
    d = np.empty(n)
    c = np.empty(n)
    nrm = np.empty((n, 3))
    pts = np.empty((n, 3))
    for i in numba.prange(n):
        p = index[i]
        material[i] = face_material[face[p]]
        d[i] = distance[p]
        c[i] = cos_incidence[p]
        for j in range(3):
            nrm[i, j] = normal[p, j]
            pts[i, j] = point[p, j]
    return material, d, c, nrm, pts


def gather_hits_reference(index, face, face_material, distance, cos_incidence, normal, point):
    """numpy reference of :func:`gather_hits`."""
    return face_material[face[index]], distance[index], cos_incidence[index], normal[index], point[index]


@numba.njit(parallel=True, cache=True)
def predict_on_object(rows, pixels, LUT_XYZ, ambient, g, XYZ_n, Lab_des, achieved_Lab, delta_E):
    """Eq. 4–5 then CIE 1976 L*a*b* and ΔE*ab of the pixels whose drive is not exact, written into the frame.

    rows : (m,) rows of ``ambient`` (n, 3) and ``g`` (n,) (the material's hits);
    pixels : (m,) their flat pixel indices; LUT_XYZ : (m, 3) what their drive
    makes in LUT_k space; XYZ_n : (3,) white, cd/m²; Lab_des : (3,).
    achieved_Lab (H·W, 3), delta_E (H·W,) float32 : out, at ``pixels``.
    """
    for i in numba.prange(rows.shape[0]):
        # int64: prange's index is uint64 where it runs in parallel, int64 elsewhere (two compiles)
        _predict_one(np.int64(i), rows[i], pixels[i], LUT_XYZ, ambient, g, XYZ_n, Lab_des, achieved_Lab, delta_E)


@numba.njit(cache=True, **NO_REFCOUNTS)
def _predict_one(i, r, p, LUT_XYZ, ambient, g, XYZ_n, Lab_des, achieved_Lab, delta_E):
    """Row i of :func:`predict_on_object` (a function of its own: parfors does not take the inlined maths). It
    allocates nothing, so it takes no reference counts: each call took and dropped one on each of its seven arrays."""
    inv_white = (1.0 / XYZ_n[0], 1.0 / XYZ_n[1], 1.0 / XYZ_n[2])
    X = (
        g[r] * LUT_XYZ[i, 0] + ambient[r, 0],
        g[r] * LUT_XYZ[i, 1] + ambient[r, 1],
        g[r] * LUT_XYZ[i, 2] + ambient[r, 2],
    )
    Lab, _ = lab_jacobian(X, inv_white)
    s = 0.0
    for j in range(3):
        achieved_Lab[p, j] = Lab[j]
        s += (Lab[j] - Lab_des[j]) ** 2
    delta_E[p] = np.sqrt(s)


def predict_on_object_reference(rows, pixels, LUT_XYZ, ambient, g, XYZ_n, Lab_des, achieved_Lab, delta_E):
    """numpy reference of :func:`predict_on_object` (colorstation.lut.transport and colorimetry)."""
    from colorstation.colorimetry import XYZ_to_Lab
    from colorstation.colorimetry import delta_E as delta_E_Lab
    from colorstation.lut.transport import on_object_XYZ

    Lab = XYZ_to_Lab(on_object_XYZ(LUT_XYZ, ambient[rows], g[rows]), XYZ_n)
    achieved_Lab[pixels] = Lab
    delta_E[pixels] = delta_E_Lab(Lab, np.broadcast_to(Lab_des, Lab.shape))
