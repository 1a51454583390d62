"""Geometry for the 3D scene view (Qt-free): surface samples, an orbit camera,
projector frusta and depth-buffered point splats.

The view is rendered in software as depth-buffered point splats: the surface
by area-spread sample points, shaded, and each projector's solved pixels at
their ray-hit points, so the gamut mask lands on the surface at the
projector's own resolution with correct occlusion (numpy, no OpenGL).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SURFACE_SAMPLES = 80_000  # points that stand for the mock-up's surface in the 3D view
MAX_SPLATS = 25_000  # solved pixels splatted per projector (strided beyond that)
MAX_RADIUS = 5  # largest splat (9 × 9 pixels); closer zoom shows gaps instead of costing more


def sample_surface(vertices: np.ndarray, faces: np.ndarray, n: int = SURFACE_SAMPLES, seed: int = 0):
    """``n`` points spread over the mesh by area (deterministic), their face normals and the
    mean spacing between them (scene units): ``points (n, 3)``, ``normals (n, 3)``, ``spacing``."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    keep = area > 0
    a, b, c, cross, area = a[keep], b[keep], c[keep], cross[keep], area[keep]
    rng = np.random.default_rng(seed)
    face = rng.choice(len(area), size=n, p=area / area.sum())
    s, r = np.sqrt(rng.random(n))[:, None], rng.random(n)[:, None]
    points = (1 - s) * a[face] + s * (1 - r) * b[face] + s * r * c[face]
    normals = cross[face] / (2 * area[face])[:, None]
    return points, normals, float(np.sqrt(area.sum() / n))


def _horizontal_axes(up: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit ``up`` and two unit axes spanning the plane perpendicular to it."""
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    ref = np.array([1.0, 0, 0]) if abs(up[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(up, ref)
    e1 /= np.linalg.norm(e1)
    return up, e1, np.cross(up, e1)


@dataclass
class OrbitCamera:
    """Perspective camera orbiting ``target`` with world ``up``; angles in degrees."""

    target: np.ndarray
    up: np.ndarray
    azimuth: float
    elevation: float
    distance: float
    fov: float = 35.0

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Eye position and the right, screen-up, forward unit vectors."""
        up, e1, e2 = _horizontal_axes(self.up)
        az, el = np.radians(self.azimuth), np.radians(self.elevation)
        direction = np.cos(el) * (np.cos(az) * e1 + np.sin(az) * e2) + np.sin(el) * up
        eye = self.target + self.distance * direction
        forward = -direction
        right = np.cross(forward, up)
        norm = np.linalg.norm(right)
        right = right / norm if norm > 1e-9 else e2  # looking straight down the up axis
        return eye, right, np.cross(right, forward), forward

    def focal_px(self, width: int, height: int) -> float:
        """Focal length in pixels: ``fov`` spans the shorter side of the view."""
        return 0.5 * min(width, height) / np.tan(np.radians(self.fov) / 2)

    def project(self, points: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """Screen coordinates (n, 2) (pixels, y down) and depth (n,) along the view axis;
        points at depth ≤ 1e-6 get NaN coordinates."""
        eye, right, upv, forward = self.basis()
        rel = np.asarray(points, dtype=np.float64) - eye
        depth = rel @ forward
        f = self.focal_px(width, height)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = width / 2 + f * (rel @ right) / depth
            y = height / 2 - f * (rel @ upv) / depth
        xy = np.stack([x, y], axis=1)
        xy[depth <= 1e-6] = np.nan
        return xy, depth

    def ray(self, xy, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """The eye (3,) and unit world direction (3,) through screen point ``xy`` (pixels, y down): the inverse of
        :meth:`project`."""
        eye, right, upv, forward = self.basis()
        f = self.focal_px(width, height)
        d = forward + ((xy[0] - width / 2) / f) * right - ((xy[1] - height / 2) / f) * upv
        return eye, d / np.linalg.norm(d)

    @classmethod
    def looking_at(cls, vertices: np.ndarray, up: np.ndarray, towards: np.ndarray | None = None):
        """A camera framing ``vertices`` and, when given, the point ``towards`` (a projector),
        seen from 40° around and 25° above the direction of ``towards``."""
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        keep = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        camera = cls((lo + hi) / 2, np.asarray(up, float), 0.0, 25.0, 1.0)
        if towards is not None:
            _, e1, e2 = _horizontal_axes(camera.up)
            d = np.asarray(towards, float) - camera.target
            camera.azimuth = float(np.degrees(np.arctan2(d @ e2, d @ e1))) + 40.0
            keep = np.vstack([keep, towards])
        camera.target = (keep.min(axis=0) + keep.max(axis=0)) / 2
        camera.fit(keep)
        return camera

    def fit(self, points: np.ndarray, margin: float = 0.85) -> None:
        """Move back along the view axis until ``points`` lie within ``margin`` of the view."""
        self.distance = float(np.linalg.norm(np.ptp(points, axis=0))) / 4 or 1.0
        for _ in range(60):
            xy, depth = self.project(points, 2, 2)  # the shorter side spans −1 … 1
            if np.all(depth > 0) and np.all(np.abs(xy - 1) <= margin):
                return
            self.distance *= 1.1


def frustum(intrinsics, pose, depth: float) -> np.ndarray:
    """Projector centre and its image corners at ``depth`` along the axis: (5, 3) world points
    (pinhole; distortion is small at the corners for this purpose)."""
    w, h = intrinsics.width, intrinsics.height
    corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    rays = np.column_stack(
        [(corners[:, 0] - intrinsics.cx) / intrinsics.fx, (corners[:, 1] - intrinsics.cy) / intrinsics.fy, np.ones(4)]
    )
    world = pose.position + depth * rays @ pose.rotation.T
    return np.vstack([pose.position, world])


def shade(normals: np.ndarray, towards_light: np.ndarray, ambient: float = 0.28) -> np.ndarray:
    """Two-sided Lambert intensity (n,) 0…1 for unit normals and a unit light direction."""
    return ambient + (1 - ambient) * np.abs(normals @ towards_light)


def splat_radius(spacing: float, depth: float, focal_px: float) -> int:
    """Half-size of square splats that cover points ``spacing`` apart at ``depth``."""
    pixels = spacing * focal_px / max(depth, 1e-9)
    return int(np.clip(np.ceil((1.5 * pixels + 1) / 2), 1, MAX_RADIUS))


def splat(
    image: np.ndarray, zbuffer: np.ndarray, xy: np.ndarray, depth: np.ndarray, colours: np.ndarray, radius: int
) -> None:
    """Draw square splats of side ``2·radius − 1`` into ``image`` (h, w, 4) uint8 through the
    depth buffer ``zbuffer`` (h·w,) float (inf = empty): the nearest splat wins, across calls."""
    h, w = image.shape[:2]
    ok = np.flatnonzero(np.all(np.isfinite(xy), axis=1))
    x0 = np.round(xy[ok, 0]).astype(np.int64)
    y0 = np.round(xy[ok, 1]).astype(np.int64)
    steps = range(1 - radius, radius)
    x = np.concatenate([x0 + dx for dy in steps for dx in steps])
    y = np.concatenate([y0 + dy for dy in steps for dx in steps])
    k = np.tile(ok, len(steps) ** 2)
    inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
    flat, k = (y * w + x)[inside], k[inside]
    d = depth[k]
    np.minimum.at(zbuffer, flat, d)
    win = d <= zbuffer[flat]
    pixels = image.reshape(-1, 4)
    pixels[flat[win], :3] = colours[k[win]]
    pixels[flat[win], 3] = 255
