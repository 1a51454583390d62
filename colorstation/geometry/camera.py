"""OpenCV pinhole model of a projector (or camera), with lens distortion.

Device frame: x right, y down, z forward (out of the lens). Pixel (u, v) has
its centre at (u, v) in K, so its ray is ``R · K⁻¹ [u, v, 1]ᵀ`` (docs/formats.md)
after undistortion. Distortion ``(k1, k2, p1, p2, k3)`` maps ideal normalised
coordinates (x, y) to distorted ones, as OpenCV's ``projectPoints`` does:

    r² = x² + y²,  c = 1 + k1 r² + k2 r⁴ + k3 r⁶
    x_d = x c + 2 p1 x y + p2 (r² + 2 x²)
    y_d = y c + p1 (r² + 2 y²) + 2 p2 x y
    u = fx x_d + cx,  v = fy y_d + cy
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from colorstation.errors import SceneError
from colorstation.geometry.pinhole import NUMPY_BELOW, pinhole_project
from colorstation.poses import Pose

# Undistortion stops when the re-distorted point is this close (normalised
# units, i.e. ~1e-9 px at f = 1000 px) to the measured one.
UNDISTORT_TOL = 1e-12
# Newton converges quadratically from x_d for any lens that is invertible over
# its image; 50 steps only guard against a non-invertible (folding) model.
UNDISTORT_MAX_ITER = 50


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a device.

    Attributes
    ----------
    width, height : int
        Image size in pixels; u runs 0…width-1, v 0…height-1.
    fx, fy : float
        Focal lengths in pixels.
    cx, cy : float
        Principal point in pixels (pixel centres at integer coordinates).
    distortion : (5,) tuple of float
        OpenCV ``(k1, k2, p1, p2, k3)``.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self):
        for name in ("width", "height"):
            value = getattr(self, name)
            if not (float(value).is_integer() and value > 0):
                raise SceneError(
                    f"{name} must be a positive whole number, got {value!r}", key=name, expected="pixels > 0"
                )
            object.__setattr__(self, name, int(value))
        for name in ("fx", "fy", "cx", "cy"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or (name in ("fx", "fy") and value <= 0):
                raise SceneError(
                    f"{name} = {value!r} is invalid",
                    key=name,
                    expected="a finite number" + (" > 0" if name[0] == "f" else ""),
                )
            object.__setattr__(self, name, value)
        dist = tuple(float(d) for d in np.asarray(self.distortion, dtype=np.float64).ravel())
        if len(dist) != 5 or not np.all(np.isfinite(dist)):
            raise SceneError(
                f"distortion {self.distortion!r} is invalid",
                key="distortion",
                expected="5 finite numbers k1 k2 p1 p2 k3",
            )
        object.__setattr__(self, "distortion", dist)

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix (3, 3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def n_pixels(self) -> int:
        return self.width * self.height


def pixel_coordinates(intr: Intrinsics) -> np.ndarray:
    """(u, v) of every pixel, (width·height, 2) float64, row-major (index v·width + u)."""
    v, u = np.divmod(np.arange(intr.n_pixels, dtype=np.int64), intr.width)
    return np.column_stack([u, v]).astype(np.float64)


def pixel_rays(intr: Intrinsics, pose: Pose, pixels=None) -> tuple[np.ndarray, np.ndarray]:
    """World rays through pixel centres.

    Parameters
    ----------
    intr : Intrinsics
    pose : Pose
        World-from-device pose (position in scene units).
    pixels : None, (n,) int or (n, 2) float
        None: every pixel, row-major (index v·width + u). Integers: such flat
        indices. Pairs: (u, v) pixel coordinates, sub-pixel allowed.

    Returns
    -------
    origins : (n, 3) float64
        The device centre (scene units), a read-only broadcast view.
    directions : (n, 3) float64
        Unit ray directions in world coordinates.

    Raises
    ------
    SceneError
        Pixel indices out of range, or a distortion model that cannot be
        inverted at some pixel.
    """
    if pixels is None:
        d = _frame_directions(intr)
    else:
        d = _device_directions(intr, _pixel_uv(intr, pixels))
    # einsum: single-threaded and faster than BLAS for (n, 3) × (3, 3)
    directions = np.einsum("ij,kj->ik", d, pose.rotation)
    return np.broadcast_to(pose.position, directions.shape), directions


def _pixel_uv(intr: Intrinsics, pixels) -> np.ndarray:
    """(n, 2) float64 (u, v) from flat indices (n,) or pairs (n, 2)."""
    pixels = np.asarray(pixels)
    if pixels.ndim == 1 and pixels.dtype.kind in "iu":
        if pixels.size and (pixels.min() < 0 or pixels.max() >= intr.n_pixels):
            raise SceneError("pixel index out of range", key="pixels", expected=f"flat indices 0…{intr.n_pixels - 1}")
        v, u = np.divmod(pixels.astype(np.int64), intr.width)
        return np.column_stack([u, v]).astype(np.float64)
    if pixels.ndim == 2 and pixels.shape[1] == 2:
        return pixels.astype(np.float64)
    raise SceneError(
        f"pixels of shape {pixels.shape} not understood",
        key="pixels",
        expected="None, (n,) flat indices or (n, 2) (u, v)",
    )


def _device_directions(intr: Intrinsics, uv: np.ndarray) -> np.ndarray:
    """Unit directions (n, 3) in the device frame through pixel coordinates (n, 2)."""
    x, y = undistort_normalized(intr.distortion, (uv[:, 0] - intr.cx) / intr.fx, (uv[:, 1] - intr.cy) / intr.fy)
    d = np.column_stack([x, y, np.ones_like(x)])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d


@lru_cache(maxsize=4)
def _frame_directions(intr: Intrinsics) -> np.ndarray:
    """Device-frame directions of every pixel, (width·height, 3), cached read-only:
    undistorting a full frame costs more than rotating it for each new pose."""
    d = _device_directions(intr, pixel_coordinates(intr))
    d.setflags(write=False)
    return d


def project_points(intr: Intrinsics, pose: Pose, points) -> tuple[np.ndarray, np.ndarray]:
    """Forward model: world points to pixel coordinates.

    Parameters
    ----------
    points : (n, 3) float
        World points in scene units.

    Returns
    -------
    uv : (n, 2) float64
        Pixel coordinates (u, v); NaN for points with depth ≤ 0.
    depth : (n,) float64
        z in the device frame (scene units).

    Without distortion and for ``pinhole.NUMPY_BELOW`` points or more, the
    numba pass of ``geometry.pinhole`` (the same pixels); otherwise
    :func:`project_points_reference`.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not any(intr.distortion) and points.shape[0] >= NUMPY_BELOW:
        return pinhole_project(intr, pose, points)
    return project_points_reference(intr, pose, points)


def project_points_reference(intr: Intrinsics, pose: Pose, points) -> tuple[np.ndarray, np.ndarray]:
    """:func:`project_points` over numpy arrays, any distortion: the same arguments and result."""
    p = pose.world_to_device(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    depth = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        front = depth > 0
        x = np.where(front, p[:, 0] / depth, np.nan)
        y = np.where(front, p[:, 1] / depth, np.nan)
    xd, yd = distort_normalized(intr.distortion, x, y)
    return np.column_stack([intr.fx * xd + intr.cx, intr.fy * yd + intr.cy]), depth


def distort_normalized(distortion, x, y) -> tuple[np.ndarray, np.ndarray]:
    """Apply the OpenCV distortion to normalised coordinates (n,), (n,)."""
    if not any(distortion):  # the identity, exactly: no passes over a frame's points
        return x, y
    _, _, p1, p2, _ = distortion
    r2 = x * x + y * y
    c = _radial(distortion, r2)
    return (x * c + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x), y * c + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y)


def undistort_normalized(distortion, xd, yd) -> tuple[np.ndarray, np.ndarray]:
    """Invert :func:`distort_normalized` by Newton's method, (n,), (n,).

    Converges until the re-distorted point is within ``UNDISTORT_TOL`` of
    (xd, yd), starting from (xd, yd).

    Raises
    ------
    SceneError
        If some point does not converge, or converges beyond a fold of the
        model (Jacobian determinant ≤ 0: a pre-image the lens cannot produce).
    """
    xd = np.asarray(xd, dtype=np.float64)
    yd = np.asarray(yd, dtype=np.float64)
    if not any(distortion):
        return xd.copy(), yd.copy()
    x, y = xd.copy(), yd.copy()
    active = np.arange(x.size)
    for _ in range(UNDISTORT_MAX_ITER):
        xa, ya = x[active], y[active]
        fx, fy = distort_normalized(distortion, xa, ya)
        ex, ey = fx - xd[active], fy - yd[active]
        keep = np.maximum(np.abs(ex), np.abs(ey)) > UNDISTORT_TOL
        active, xa, ya, ex, ey = active[keep], xa[keep], ya[keep], ex[keep], ey[keep]
        if active.size == 0:
            break
        j11, j12, j21, j22 = _jacobian(distortion, xa, ya)
        det = j11 * j22 - j12 * j21
        x[active] = xa - (j22 * ex - j12 * ey) / det
        y[active] = ya - (j11 * ey - j21 * ex) / det
    j11, j12, j21, j22 = _jacobian(distortion, x, y)
    # both eigenvalues of a radial lens positive: orientation kept (det > 0)
    # and the point not mirrored through the centre (radial factor > 0)
    folded = ~((j11 * j22 - j12 * j21 > 0) & (_radial(distortion, x * x + y * y) > 0))
    if active.size or folded.any():
        raise SceneError(
            f"lens distortion cannot be inverted at {max(active.size, folded.sum())} pixels",
            key="distortion",
            expected="a distortion model invertible over the image",
        )
    return x, y


def _radial(distortion, r2):
    """Radial factor c = 1 + k1 r² + k2 r⁴ + k3 r⁶."""
    k1, k2, _, _, k3 = distortion
    return 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))


def _jacobian(distortion, x, y):
    """Partial derivatives ∂(x_d, y_d)/∂(x, y) of the distortion: j11, j12, j21, j22."""
    k1, k2, p1, p2, k3 = distortion
    r2 = x * x + y * y
    c = _radial(distortion, r2)
    dc = 2.0 * (k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2))  # ∂c/∂x = dc·x, ∂c/∂y = dc·y
    return (
        c + dc * x * x + 2.0 * p1 * y + 6.0 * p2 * x,
        dc * x * y + 2.0 * p1 * x + 2.0 * p2 * y,
        dc * x * y + 2.0 * p1 * x + 2.0 * p2 * y,
        c + dc * y * y + 6.0 * p1 * y + 2.0 * p2 * x,
    )
