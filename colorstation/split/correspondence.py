"""Which pixels of two projectors light the same surface point (paper Sec. 6).

For each pixel of projector a that hits the object at a point Q, the partner
is the pixel of projector b nearest to Q's projection into b's image, kept
only when b's own ray through that pixel ends at Q: same material and a
ray-cast distance within ``DEPTH_TOLERANCE_PIXELS`` footprints of |Q − c_b|.
A point hidden from b (by a fold, a box, the object's own far side) is
therefore not overlap, even though it projects into b's image.

Registration assumption (paper Sec. 6.2): the correspondence is
nearest-pixel, i.e. b's pixel is taken to light Q with its full size. The
real footprints of q_a and q_b overlap only partly, so the colour at Q mixes
neighbouring pixels of b; ``colorstation.split.overlap`` keeps the drive images
smooth across the overlap so that this half-pixel misregistration changes
the sum negligibly, except within a pixel of where the overlap ends or the
material changes. The other projector's form factor at Q is computed at Q
itself (its distance and incidence there), not at the partner's hit. The
relation is not symmetric: b's partner of a's pixel may itself have a
different partner, or none (at material edges, occluder silhouettes).
"""

from __future__ import annotations

import numpy as np

from colorstation.geometry.camera import Intrinsics, project_points
from colorstation.solve.pixels import PixelGeometry
from colorstation.split.match import match_kernel

DEPTH_TOLERANCE_PIXELS = 2.0
"""Allowed |d_b(q_b) − |Q − c_b|| in pixel footprints of b at Q.

The nearest pixel's centre is at most √2/2 pixel from Q's projection, so on
a surface inclined by θ to b's ray its hit is up to 0.71 · footprint · tan θ
deeper or shallower; twice that leaves room for curvature within a pixel
while an occluder or a fold, standing off the surface by many footprints,
is rejected.
"""

MIN_COS = 0.05
"""Cosine below which tan θ of the tolerance is capped (grazing incidence, ≈ 87°)."""
BLOCK = 1 << 18
"""Points of a between two cancellation checks (~15 ms of projection and tests on two cores)."""


def partner_rows(
    geometry_a: PixelGeometry,
    geometry_b: PixelGeometry,
    intrinsics_b: Intrinsics,
    *,
    same_material: bool = True,
    check=None,
) -> np.ndarray:
    """Row in ``geometry_b`` of the pixel of b that lights each point of ``geometry_a``.

    Parameters
    ----------
    geometry_a, geometry_b : PixelGeometry of projectors a and b (their poses set)
    intrinsics_b : Intrinsics of b at the resolution ``geometry_b`` was cast at
    same_material : keep only partners whose own hit is a's material (the
        split's overlap); False also keeps b's pixels whose ray ends on the
        other side of a material edge within the depth tolerance — they
        light Q all the same (the border band of ``split.overlap``)
    check : called before each block of :data:`BLOCK` points (a caller's way
        to stop by raising); every point is tested on its own, so the blocks
        change no result

    Returns
    -------
    (n_a,) int64
        Index into ``geometry_b``'s per-hit arrays, −1 where b does not light
        the point (outside its image, behind it, occluded, another material,
        or the surface facing away from b).
    """
    out = np.full(geometry_a.point.shape[0], -1, dtype=np.int64)
    row_of_pixel = np.full(geometry_b.size, -1, dtype=np.int64)
    row_of_pixel[geometry_b.index] = np.arange(geometry_b.index.size)
    for start in range(0, out.size, BLOCK):
        if check is not None:
            check()
        block = slice(start, start + BLOCK)
        out[block] = _partners(geometry_a, geometry_b, intrinsics_b, same_material, row_of_pixel, block)
    return out


def _partners(geometry_a, geometry_b, intrinsics_b, same_material: bool, row_of_pixel, block: slice) -> np.ndarray:
    """:func:`partner_rows` of the points ``block`` of a; ``row_of_pixel`` (H_b · W_b,) b's row of each pixel or −1."""
    point = geometry_a.point[block]
    uv, depth = project_points(intrinsics_b, geometry_b.pose, point)
    out = np.empty(point.shape[0], dtype=np.int64)
    match_kernel(
        uv,
        depth,
        point,
        geometry_a.normal[block],
        geometry_a.material[block],
        row_of_pixel,
        geometry_b.distance,
        geometry_b.material,
        np.asarray(geometry_b.pose.position, dtype=np.float64),
        geometry_b.width,
        geometry_b.height,
        0.5 * (intrinsics_b.fx + intrinsics_b.fy),
        MIN_COS,
        DEPTH_TOLERANCE_PIXELS,
        same_material,
        out,
    )
    return out


def same_material(rows: np.ndarray, geometry_a: PixelGeometry, geometry_b: PixelGeometry) -> np.ndarray:
    """``rows`` (n_a,) of :func:`partner_rows` with ``same_material=False``, −1 where b's hit is another material.

    The same as ``partner_rows(..., same_material=True)``, without projecting again.
    """
    out = rows.copy()
    hit = np.flatnonzero(rows >= 0)
    out[hit[geometry_b.material[rows[hit]] != geometry_a.material[hit]]] = -1
    return out
