"""World points to pixel coordinates through a lens without distortion, in one numba pass.

``geometry.camera.project_points`` is the forward model: the device frame
(R, C of the pose: p = (X − C) R), the perspective division and the OpenCV
distortion. Without distortion (every bundled and simulated projector) the
numpy path's nine passes over the points (an einsum, two masked divisions,
a stack) are one pass here, with the same arithmetic in the same order, so
the pixels are the same to the bit; ``tests/geometry/test_camera.py`` holds
it to the numpy path. :func:`toward_lens` is the per-point geometry the
numba kernels that test what a projector sees share (its distance and
incidence at a hit).
"""

from __future__ import annotations

import numba
import numpy as np

NUMPY_BELOW = 1 << 14
"""Points below which ``camera.project_points`` keeps its numpy path (a parallel launch costs more than they do)."""


def _pinhole(
    points,  # (n, 3) world points, scene units
    R,  # (3, 3) the pose's rotation: device coordinates p = (X − C) R
    C,  # (3,) the pose's centre, scene units
    fx, fy, cx, cy,  # the intrinsics, pixels
    uv,  # (n, 2) out: pixel coordinates (u, v), NaN where the depth is ≤ 0
    depth,  # (n,) out: z in the device frame, scene units
):  # fmt: skip
    """The pinhole projection of every point (camera.project_points without distortion)."""
    for i in numba.prange(points.shape[0]):
        d0 = points[i, 0] - C[0]
        d1 = points[i, 1] - C[1]
        d2 = points[i, 2] - C[2]
        p0 = d0 * R[0, 0] + d1 * R[1, 0] + d2 * R[2, 0]
        p1 = d0 * R[0, 1] + d1 * R[1, 1] + d2 * R[2, 1]
        z = d0 * R[0, 2] + d1 * R[1, 2] + d2 * R[2, 2]
        depth[i] = z
        if z > 0:
            uv[i, 0] = fx * (p0 / z) + cx
            uv[i, 1] = fy * (p1 / z) + cy
        else:
            uv[i, 0] = uv[i, 1] = np.nan


pinhole_kernel = numba.njit(cache=True, parallel=True, error_model="numpy")(_pinhole)


@numba.njit(cache=True, inline="always", error_model="numpy")
def toward_lens(position, point, normal, q):
    """(d, cos θ) of hit q toward a lens centre ``position`` (3,): d = |C − X_q| (scene units) and the
    cosine between its normal ``normal[q]`` and C − X_q; ``point``, ``normal`` (n, 3)."""
    t0 = position[0] - point[q, 0]
    t1 = position[1] - point[q, 1]
    t2 = position[2] - point[q, 2]
    d = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    return d, (normal[q, 0] * t0 + normal[q, 1] * t1 + normal[q, 2] * t2) / d


def pinhole_project(intr, pose, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """uv (n, 2) and depth (n,) of world points (n, 3) float64 through ``intr`` (no distortion) at ``pose``."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    n = points.shape[0]
    uv, depth = np.empty((n, 2)), np.empty(n)
    pinhole_kernel(
        points,
        np.ascontiguousarray(pose.rotation, dtype=np.float64),
        np.ascontiguousarray(pose.position, dtype=np.float64),
        float(intr.fx),
        float(intr.fy),
        float(intr.cx),
        float(intr.cy),
        uv,
        depth,
    )
    return uv, depth
