"""Where another projector's black level reaches a hit: its light there, in one numba pass per point.

``stray.compensation.StrayLight.black_XYZ`` adds each other projector B's
black level g_B(q) · LUT_k^B(0) to every hit q that B sees: q projects into
B's image, faces B, and B's depth image there (``BLACK_SCALE``) meets q
within ``DEPTH_TOLERANCE`` of its distance. :func:`black_light_kernel`
does the pixel look-up, the tests, g_B = cos θ / (π d²) and the sum per
point in one parallel pass (the numpy path made ~15 passes over a frame's
hits, and the sum two more); :func:`black_light_reference` does the same
over arrays, and the test holds them equal. Both sum the dot products in index order (the einsum
they replace summed in its own: the form factors moved by rounding, at most
7e-14 of their value, and no hit's visibility changed).
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.geometry.pinhole import toward_lens


@numba.njit(cache=True, parallel=True, error_model="numpy")
def black_light_kernel(
    uv,  # (n, 2) pixel coordinates of the hits in B's depth image, NaN behind B
    point,  # (n, 3) the hits, scene units
    normal,  # (n, 3) their unit normals
    material,  # (n,) int64 material of each hit
    position,  # (3,) B's lens centre, scene units
    depth,  # (H, W) B's distance to what each pixel of its depth image hits (inf: nothing, -inf: occluded)
    tolerance,  # allowed |depth − d| as a share of d
    black,  # (K, 3) LUT_k^B(0) of each material k, cd/m² at unit form factor
    out,  # (n, 3) in and out: g_B · LUT_k^B(0) added where B sees the hit, cd/m²
):  # fmt: skip
    """B's black level at each hit it sees (B's depth image meets the hit), added to ``out``."""
    height, width = depth.shape
    for q in numba.prange(out.shape[0]):
        d, cos = toward_lens(position, point, normal, q)
        if not (np.isfinite(uv[q, 0]) and np.isfinite(uv[q, 1])):
            continue
        u = np.rint(uv[q, 0])
        v = np.rint(uv[q, 1])
        if not (u >= 0 and u < width and v >= 0 and v < height and cos > 0):
            continue
        if abs(depth[np.int64(v), np.int64(u)] - d) < tolerance * d:
            g = cos / (np.pi * (d * d))
            k = material[q]
            for c in range(3):
                out[q, c] += g * black[k, c]


def black_light_reference(uv, point, normal, material, position, depth, tolerance, black, out):
    """numpy reference of :func:`black_light_kernel`: the same arguments and result."""
    height, width = depth.shape
    t = position - point
    d = np.sqrt(t[:, 0] * t[:, 0] + t[:, 1] * t[:, 1] + t[:, 2] * t[:, 2])
    cos = (normal[:, 0] * t[:, 0] + normal[:, 1] * t[:, 1] + normal[:, 2] * t[:, 2]) / d
    ok = np.isfinite(uv).all(axis=1)
    u = np.where(ok, np.round(uv[:, 0]), -1).astype(np.int64)
    v = np.where(ok, np.round(uv[:, 1]), -1).astype(np.int64)
    ok &= (u >= 0) & (u < width) & (v >= 0) & (v < height) & (cos > 0)
    seen = np.zeros(len(d), dtype=bool)
    seen[ok] = np.abs(depth[v[ok], u[ok]] - d[ok]) < tolerance * d[ok]
    out[seen] += (cos[seen] / (np.pi * d[seen] ** 2))[:, None] * black[material[seen]]
