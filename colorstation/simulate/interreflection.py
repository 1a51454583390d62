"""Truth with interreflection: the light a mock-up's faces throw on each other.

Written from the definitions, independently of :mod:`colorstation.stray`
(which the engine uses), so the engine can be checked against it. The
surface is cut into small elements; each gets the projectors' light of the
pixel it projects to (paper eq. 4 as irradiance, ``E = L_c · cos / d²``)
and the room light; radiosity ``B = m ⊙ (E_0 + Σ F B)`` is iterated
``bounces`` times with element-to-point form factors in the regularised
point form ``A cosθ cosθ' / (π r² + A)`` (bounded where an element touches
the receiver). Elements nearer a query point than ``REFINE_RADII`` sizes are
split ``REFINE × REFINE`` for its gather. Nothing occludes between faces
here (true of the concave test corners it is used with).
"""

from __future__ import annotations

import numpy as np

from colorstation.geometry.camera import project_points
from colorstation.simulate.physics import ambient_irradiance

REFINE_RADII = 3.0
REFINE = 4
# query points per block of the gather (memory: block × elements × 4 bytes)
BLOCK = 512


def surface_elements(triangles: np.ndarray, normals: np.ndarray, size: float):
    """Cut triangles (F, 3, 3) with lit-side normals (F, 3) into elements of edge ≤ ``size``.

    Returns centroid (n, 3), normal (n, 3), area (n,), face (n,) int64, corners (n, 3, 3).
    """
    out = {"c": [], "n": [], "a": [], "f": [], "t": []}
    for f, tri in enumerate(triangles):
        m = max(1, int(np.ceil(np.linalg.norm(tri - np.roll(tri, 1, axis=0), axis=1).max() / size)))
        e1, e2 = (tri[1] - tri[0]) / m, (tri[2] - tri[0]) / m
        for i in range(m):
            for j in range(m - i):
                corners = [tri[0] + i * e1 + j * e2, tri[0] + (i + 1) * e1 + j * e2, tri[0] + i * e1 + (j + 1) * e2]
                out["t"].append(corners)
                if i + j <= m - 2:
                    out["t"].append(
                        [
                            tri[0] + (i + 1) * e1 + j * e2,
                            tri[0] + (i + 1) * e1 + (j + 1) * e2,
                            tri[0] + i * e1 + (j + 1) * e2,
                        ]
                    )
        count = m * m
        out["f"] += [f] * count
        out["n"] += [normals[f]] * count
    t = np.asarray(out["t"], dtype=np.float64)
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    return t.mean(axis=1), np.asarray(out["n"]), area, np.asarray(out["f"], dtype=np.int64), t


def projected_irradiance(model, intr, pose, rgb_image: np.ndarray, points, normals) -> np.ndarray:
    """Irradiance (n, n_λ) W m⁻² nm⁻¹ of a projector showing ``rgb_image`` (h, w, 3) at points (n, 3).

    Each point takes the drive of the pixel it projects to (nearest);
    points outside the image, behind the lens or facing away get none.
    """
    uv, depth = project_points(intr, pose, points)
    h, w = rgb_image.shape[:2]
    ok = np.isfinite(uv).all(axis=1) & (depth > 0)
    u = np.where(ok, np.round(uv[:, 0]), 0).astype(np.int64)
    v = np.where(ok, np.round(uv[:, 1]), 0).astype(np.int64)
    ok &= (u >= 0) & (u < w) & (v >= 0) & (v < h)
    rgb = np.nan_to_num(rgb_image[v.clip(0, h - 1), u.clip(0, w - 1)].astype(np.float64), nan=0.0)
    to_lens = pose.position - points
    d = np.linalg.norm(to_lens, axis=1)
    cos = np.clip(np.einsum("ij,ij->i", to_lens, normals) / d, 0.0, None)
    E = model.lens_radiance(rgb) * (cos / d**2)[:, None]
    return np.where(ok[:, None], E, 0.0)


def _form_factors(points, normals, centroid, normal, area) -> np.ndarray:
    """Regularised point form factors (q, n) from elements to receivers (points, normals)."""
    r = centroid[None, :, :] - points[:, None, :]
    d2 = np.einsum("qnj,qnj->qn", r, r)
    d = np.sqrt(d2)
    cos_r = np.clip(np.einsum("qnj,qj->qn", r, normals) / np.where(d > 0, d, 1), 0, None)
    cos_s = np.clip(-np.einsum("qnj,nj->qn", r, normal) / np.where(d > 0, d, 1), 0, None)
    return np.where(d > 0, area * cos_r * cos_s / (np.pi * d2 + area), 0.0)


def _sub_centroids(corners: np.ndarray) -> np.ndarray:
    """Centroids (n, REFINE², 3) of each element (corners (n, 3, 3)) split REFINE × REFINE."""
    m = REFINE
    st = [((i + 1 / 3) / m, (j + 1 / 3) / m) for i in range(m) for j in range(m - i)]
    st += [((i + 2 / 3) / m, (j + 2 / 3) / m) for i in range(m) for j in range(m - i - 1)]
    st = np.asarray(st)
    bary = np.column_stack([1 - st.sum(axis=1), st])
    return np.einsum("sk,nkj->nsj", bary, corners)


def gather(points, normals, elements, B) -> np.ndarray:
    """Irradiance (q, n_λ) at points (q, 3) with normals (q, 3) from elements' radiosity B (n, n_λ)."""
    centroid, normal, area, _, corners = elements
    size = np.sqrt(2 * area)
    sub = _sub_centroids(corners)
    E = np.zeros((len(points), B.shape[1]))
    for s in range(0, len(points), BLOCK):
        p, n = points[s : s + BLOCK], normals[s : s + BLOCK]
        F = _form_factors(p, n, centroid, normal, area)
        d = np.linalg.norm(centroid[None] - p[:, None], axis=2)
        q, e = np.nonzero(d < REFINE_RADII * size[None])
        F[q, e] = 0.0
        r = sub[e] - p[q][:, None, :]
        d2 = np.einsum("ksj,ksj->ks", r, r)
        dist = np.sqrt(d2)
        cos_r = np.clip(np.einsum("ksj,kj->ks", r, n[q]) / dist, 0, None)
        cos_s = np.clip(-np.einsum("ksj,kj->ks", r, normal[e]) / dist, 0, None)
        a = (area[e] / REFINE**2)[:, None]
        f = np.sum(a * cos_r * cos_s / (np.pi * d2 + a), axis=1)
        E[s : s + BLOCK] = F @ B
        np.add.at(E, s + q, f[:, None] * B[e])
    return E


def interreflected_irradiance(
    elements, reflectance, E_direct, points, normals, bounces: int, *, E_up=None, up=(0, 0, 1), floor_ratio=0.0
) -> np.ndarray:
    """Indirect irradiance (q, n_λ) at points after ``bounces`` of the elements' light.

    elements : from :func:`surface_elements`; reflectance : (n, n_λ) of each
    element; E_direct : (n, n_λ) projector irradiance on each element; room
    light ``E_up`` (n_λ,) with ``up``/``floor_ratio`` joins the direct light.
    """
    centroid, normal = elements[0], elements[1]
    E0 = E_direct if E_up is None else E_direct + ambient_irradiance(E_up, up, floor_ratio, normal)
    B = reflectance * E0
    if bounces > 1:
        F = np.concatenate(
            [
                _form_factors(centroid[s : s + BLOCK], normal[s : s + BLOCK], centroid, normal, elements[2])
                for s in range(0, len(centroid), BLOCK)
            ]
        ).astype(np.float32)
        for _ in range(bounces - 1):
            B = reflectance * (E0 + F @ B)
    return gather(points, normals, elements, B)
