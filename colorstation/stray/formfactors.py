"""Diffuse form factors from receivers to patches, with visibility from the ray caster.

The irradiance a receiver (point x, normal n) gets from a Lambertian patch
of radiosity B (exitance, W m⁻² nm⁻¹) is ``E = F · B`` with the point-to-
polygon form factor (Lambert's contour integral, exact for any distance):

    F = 1/(2π) Σ_edges γ_i · n · (r_i × r_{i+1}) / |r_i × r_{i+1}|

where r_i are the patch's corners relative to x (clipped to the half-space
in front of the receiver) and γ_i the angle between r_i and r_{i+1}. Far
patches (distance > ``FAR_RADII`` × the patch's size) use the point form
``A cosθ cosθ' / (π r²)``, which agrees there to < 1 %. Visibility is that
of one ray from the receiver's patch to the source patch's centroid: shadows
between surfaces resolve to the patch size.
"""

from __future__ import annotations

import numba
import numpy as np

# Beyond this many patch radii the point form factor is used (relative error < 1 %).
FAR_RADII = 4.0
# Receivers are moved this share of h off their surface for the visibility rays.
RAY_OFFSET = 1e-3
# Form factors below this are dropped (a patch that far sends < 1e-6 of its light).
NEGLIGIBLE = 1e-7


@numba.njit(cache=True)
def _clip(x, n, tri):
    """The triangle (3, 3) clipped to n·(p − x) > 0: up to 4 corners (k, 3) and k."""
    out = np.empty((4, 3))
    k = 0
    eps = 1e-12
    for a in range(3):
        b = (a + 1) % 3
        da = n @ (tri[a] - x)
        db = n @ (tri[b] - x)
        if da > eps:
            out[k] = tri[a]
            k += 1
        if (da > eps) != (db > eps):
            t = (eps - da) / (db - da)
            out[k] = tri[a] + t * (tri[b] - tri[a])
            k += 1
    return out, k


@numba.njit(cache=True)
def point_triangle_form_factor(x, n, tri):
    """Exact form factor (dimensionless) from a differential area (x (3,), unit n (3,)) to a triangle (3, 3)."""
    poly, k = _clip(x, n, tri)
    if k < 3:
        return 0.0
    s = 0.0
    for a in range(k):
        ra = poly[a] - x
        rb = poly[(a + 1) % k] - x
        c = np.cross(ra, rb)
        cn = np.sqrt(c @ c)
        if cn < 1e-300:
            continue
        la = np.sqrt(ra @ ra)
        lb = np.sqrt(rb @ rb)
        if la == 0.0 or lb == 0.0:
            continue
        gamma = np.arccos(min(1.0, max(-1.0, (ra @ rb) / (la * lb))))
        s += gamma * (n @ c) / cn
    return abs(s) / (2.0 * np.pi)


def point_triangle_form_factor_reference(x, n, tri, m: int = 64):
    """numpy reference of :func:`point_triangle_form_factor`: the point form over m² sub-triangles.

    Converges as 1/m² away from the triangle; x (3,), n (3,) unit, tri (3, 3).
    """
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    up = i + j <= m - 1
    down = i + j <= m - 2
    s = np.concatenate([(i[up] + 1 / 3) / m, (i[down] + 2 / 3) / m])
    t = np.concatenate([(j[up] + 1 / 3) / m, (j[down] + 2 / 3) / m])
    pts = tri[0] + s[:, None] * (tri[1] - tri[0]) + t[:, None] * (tri[2] - tri[0])
    cross = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    area = 0.5 * np.linalg.norm(cross)
    ns = cross / (2 * area)
    r = pts - x
    d2 = np.einsum("ij,ij->i", r, r)
    cos_r = np.clip(r @ n / np.sqrt(d2), 0, None)
    cos_s = np.abs(r @ ns) / np.sqrt(d2)
    return float(np.sum(cos_r * cos_s / (np.pi * d2)) * area / m**2)


@numba.njit(parallel=True, cache=True)
def form_factor_matrix(points, normals, own_patch, triangle, centroid, normal, area, radius, visible_rows, visible):
    """Form factors (m, P) float32 from receivers (points (m, 3), normals (m, 3)) to patches.

    own_patch : (m,) the receiver's patch, whose row of ``visible`` applies;
    triangle (P, 3, 3), centroid (P, 3), normal (P, 3) lit side, area (P,),
    radius (P,) patch size; visible_rows (P,) row of each patch in
    ``visible`` (bool (V, P)), −1 = all visible.
    """
    m = points.shape[0]
    P = area.shape[0]
    out = np.zeros((m, P), np.float32)
    for r in numba.prange(m):
        x = points[r]
        n = normals[r]
        row = visible_rows[own_patch[r]]
        for p in range(P):
            if p == own_patch[r] or (row >= 0 and not visible[row, p]):
                continue
            d = centroid[p] - x
            d2 = d @ d
            # the receiver must be in front of the patch's lit side
            if normal[p] @ (x - triangle[p, 0]) <= 0.0:
                continue
            if d2 > (FAR_RADII * radius[p]) ** 2:
                dist = np.sqrt(d2)
                cr = (n @ d) / dist
                cs = -(normal[p] @ d) / dist
                f = area[p] * cr * cs / (np.pi * d2) if (cr > 0 and cs > 0) else 0.0
            else:
                f = point_triangle_form_factor(x, n, triangle[p])
            if f > NEGLIGIBLE:
                out[r, p] = f
    return out


@numba.njit(parallel=True, cache=True)
def _pairs(centroid, normal, P):
    """Patch pairs (a, b), a < b, that face each other (candidates for a visibility ray), (k, 2) int64."""
    count = np.zeros(P, np.int64)
    for a in numba.prange(P):
        c = 0
        for b in range(a + 1, P):
            d = centroid[b] - centroid[a]
            if normal[a] @ d > 0 and normal[b] @ d < 0:
                c += 1
        count[a] = c
    start = np.zeros(P + 1, np.int64)
    for a in range(P):
        start[a + 1] = start[a] + count[a]
    out = np.empty((start[P], 2), np.int64)
    for a in numba.prange(P):
        k = start[a]
        for b in range(a + 1, P):
            d = centroid[b] - centroid[a]
            if normal[a] @ d > 0 and normal[b] @ d < 0:
                out[k, 0] = a
                out[k, 1] = b
                k += 1
    return out


def patch_visibility(caster, centroid: np.ndarray, normal: np.ndarray, h: float) -> np.ndarray:
    """(P, P) bool: the segment between two facing patches' centroids is free of the mesh."""
    P = len(centroid)
    visible = np.zeros((P, P), dtype=bool)
    pairs = _pairs(centroid, normal, P)
    if len(pairs) == 0:
        return visible
    a, b = pairs[:, 0], pairs[:, 1]
    origin = centroid[a] + RAY_OFFSET * h * normal[a]
    target = centroid[b] + RAY_OFFSET * h * normal[b]
    d = target - origin
    length = np.linalg.norm(d, axis=1)
    hits = caster.cast(origin, d / length[:, None])
    free = ~(hits.distance < length * (1 - 1e-6))
    visible[a[free], b[free]] = True
    visible[b[free], a[free]] = True
    return visible
