"""The depth test of the correspondence: which projected points of a hit b's pixel there (one pass per point).

``split.correspondence.partner_rows`` projects each point Q of projector a
into b's image (``geometry.camera.project_points``) and keeps b's nearest
pixel only when b's own ray through it ends at Q: a ray-cast distance
within ``DEPTH_TOLERANCE_PIXELS`` footprints × (1 + tan θ_b) of |Q − c_b|,
the surface facing b and (for the split's partners) the same material.
:func:`match_kernel` does the rounding, the look-up and the tests per
point in one parallel numba pass (the numpy path made ~25 passes over a
frame's points); :func:`match_reference` does the same over arrays, and the
test holds them equal.

Both take the same arguments: uv (n, 2) pixel coordinates of the points in
b (NaN behind b) and depth (n,) in b's device frame; point, normal (n, 3)
a's hits; material (n,) a's materials; row_of_pixel (H_b · W_b,) int64,
b's row of each pixel or −1; distance_b (n_b,) and material_b (n_b,) b's
hits; position_b (3,) b's lens centre; width, height of b's image; focal
(fx + fy) / 2 of b in pixels; min_cos, the cosine below which tan θ is
capped; tolerance_pixels; same_material (bool); out (n,) int64, b's row
or −1.
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.geometry.pinhole import toward_lens


@numba.njit(cache=True, parallel=True, error_model="numpy")
def match_kernel(
    uv,  # (n, 2) pixel coordinates of the points in b's image, NaN behind b
    depth,  # (n,) z of the points in b's device frame
    point,  # (n, 3) a's hits, scene units
    normal,  # (n, 3) a's unit normals there
    material,  # (n,) a's material of each hit
    row_of_pixel,  # (H_b · W_b,) int64 b's row of each pixel, −1 where it hits nothing
    distance_b,  # (n_b,) b's ray-cast distance of each of its hits
    material_b,  # (n_b,) b's material of each of its hits
    position_b,  # (3,) b's lens centre, scene units
    width,  # b's image width, pixels
    height,  # b's image height, pixels
    focal,  # (fx + fy) / 2 of b, pixels
    min_cos,  # cosine below which tan θ_b is capped
    tolerance_pixels,  # allowed depth difference in footprints of b
    same_material,  # keep only partners of a's material
    out,  # (n,) int64 out: b's row lighting each point, −1 for none
):  # fmt: skip
    """b's row of the pixel nearest to each point's projection, where its depth and material agree."""
    for q in numba.prange(out.shape[0]):
        out[q] = -1
        u = np.rint(uv[q, 0])
        v = np.rint(uv[q, 1])
        if not (depth[q] > 0 and u >= 0 and u < width and v >= 0 and v < height):
            continue
        row = row_of_pixel[np.int64(v) * width + np.int64(u)]
        if row < 0:
            continue
        d, cos_b = toward_lens(position_b, point, normal, q)
        c = min(max(cos_b, min_cos), 1.0)
        tolerance = tolerance_pixels * (d / focal) * (1.0 + np.sqrt(1.0 - c**2) / c)
        if not (cos_b > 0 and abs(distance_b[row] - d) <= tolerance):
            continue
        if same_material and material_b[row] != material[q]:
            continue
        out[q] = row


def match_reference(
    uv,
    depth,
    point,
    normal,
    material,
    row_of_pixel,
    distance_b,
    material_b,
    position_b,
    width,
    height,
    focal,
    min_cos,
    tolerance_pixels,
    same_material,
    out,
):
    """numpy reference of :func:`match_kernel`: the same arguments and result."""
    out[:] = -1
    with np.errstate(invalid="ignore"):
        u = np.round(uv[:, 0])
        v = np.round(uv[:, 1])
        inside = (depth > 0) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
    cand = np.flatnonzero(inside)
    rows = row_of_pixel[v[cand].astype(np.int64) * width + u[cand].astype(np.int64)]
    hit = rows >= 0
    cand, rows = cand[hit], rows[hit]
    to_b = position_b - point[cand]
    d = np.sqrt(np.einsum("ij,ij->i", to_b, to_b))
    cos_b = np.einsum("ij,ij->i", to_b, normal[cand]) / d
    c = np.clip(cos_b, min_cos, 1.0)
    tolerance = tolerance_pixels * (d / focal) * (1.0 + np.sqrt(1.0 - c**2) / c)
    same = (cos_b > 0) & (np.abs(distance_b[rows] - d) <= tolerance)
    if same_material:
        same &= material_b[rows] == material[cand]
    out[cand[same]] = rows[same]
