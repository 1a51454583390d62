"""Where another projector's black level reaches a hit: its form factor there, in one numba pass per point.

``stray.compensation.StrayLight.black_XYZ`` adds each other projector B's
black level g_B(q) · LUT_k^B(0) to every hit q that B sees: q projects into
B's image, faces B, and B's depth image there (``BLACK_SCALE``) meets q
within ``DEPTH_TOLERANCE`` of its distance. :func:`black_form_factor_kernel`
does the pixel look-up, the tests and g_B = cos θ / (π d²) per point in one
parallel pass (the numpy path made ~15 passes over a frame's hits);
:func:`black_form_factor_reference` does the same over arrays, and the test
holds them equal. Both sum the dot products in index order (the einsum
they replace summed in its own: the form factors moved by rounding, at most
7e-14 of their value, and no hit's visibility changed).
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.geometry.pinhole import toward_lens


@numba.njit(cache=True, parallel=True, error_model="numpy")
def black_form_factor_kernel(
    uv,  # (n, 2) pixel coordinates of the hits in B's depth image, NaN behind B
    point,  # (n, 3) the hits, scene units
    normal,  # (n, 3) their unit normals
    position,  # (3,) B's lens centre, scene units
    depth,  # (H, W) B's distance to what each pixel of its depth image hits (inf: nothing, -inf: occluded)
    tolerance,  # allowed |depth − d| as a share of d
    out,  # (n,) out: g_B = cos θ / (π d²) at each hit, 0 where B does not see it
):  # fmt: skip
    """B's form factor at each hit it sees (B's depth image meets the hit), 0 elsewhere."""
    height, width = depth.shape
    for q in numba.prange(out.shape[0]):
        out[q] = 0.0
        d, cos = toward_lens(position, point, normal, q)
        if not (np.isfinite(uv[q, 0]) and np.isfinite(uv[q, 1])):
            continue
        u = np.rint(uv[q, 0])
        v = np.rint(uv[q, 1])
        if not (u >= 0 and u < width and v >= 0 and v < height and cos > 0):
            continue
        if abs(depth[np.int64(v), np.int64(u)] - d) < tolerance * d:
            out[q] = cos / (np.pi * (d * d))


def black_form_factor_reference(uv, point, normal, position, depth, tolerance, out):
    """numpy reference of :func:`black_form_factor_kernel`: the same arguments and result."""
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
    out[:] = np.where(seen, cos / (np.pi * d**2), 0.0)
