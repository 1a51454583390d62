"""Geometry for the 3D scene view (Qt-free): a decimated display mesh, an orbit
camera, projector frusta and point splats of a solved frame on the surface.

The view is rendered in software (QPainter, painter's algorithm): the mesh is
shaded at a decimated resolution, and each projector's solved pixels are
splatted at their ray-hit points, so the gamut mask lands on the surface at
the projector's own resolution, occlusion included (only hit points exist).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DISPLAY_FACES = 3000  # painter's algorithm cost: ~10 µs per polygon with QPainter
MAX_SPLATS = 60_000  # solved pixels splatted per projector (strided beyond that)


def decimate(vertices: np.ndarray, faces: np.ndarray, target_faces: int = DISPLAY_FACES):
    """Vertex-clustering decimation to at most ``target_faces`` faces (or a 4-cell grid).

    Returns ``vertices (V', 3)``, ``faces (F', 3)`` and ``normals (F', 3)`` (unit, from the
    original winding).
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    lo = vertices.min(axis=0)
    extent = float(np.ptp(vertices, axis=0).max()) or 1.0
    cells = 256
    while True:
        if len(faces) <= target_faces:
            v, f = vertices, faces
        else:
            keys = np.floor((vertices - lo) / (extent / cells)).astype(np.int64)
            _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
            inverse = inverse.reshape(-1)
            v = np.zeros((len(counts), 3))
            np.add.at(v, inverse, vertices)
            v /= counts[:, None]
            f = inverse[faces]
            f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
            _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
            f = f[np.sort(first)]
        if len(f) <= target_faces or cells <= 4:
            n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
            return v, f, n
        cells = max(4, int(cells * 0.7))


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

    def project(self, points: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """Screen coordinates (n, 2) (pixels, y down) and depth (n,) along the view axis;
        points at depth ≤ 1e-6 get NaN coordinates."""
        eye, right, upv, forward = self.basis()
        rel = np.asarray(points, dtype=np.float64) - eye
        depth = rel @ forward
        f = 0.5 * height / np.tan(np.radians(self.fov) / 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = width / 2 + f * (rel @ right) / depth
            y = height / 2 - f * (rel @ upv) / depth
        xy = np.stack([x, y], axis=1)
        xy[depth <= 1e-6] = np.nan
        return xy, depth

    @classmethod
    def looking_at(cls, vertices: np.ndarray, up: np.ndarray, towards: np.ndarray | None = None):
        """A camera framing ``vertices``, seen from the side of ``towards`` (e.g. a projector),
        turned 35° around and raised 20°."""
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        target = (lo + hi) / 2
        radius = float(np.linalg.norm(hi - lo)) / 2 or 1.0
        camera = cls(target, np.asarray(up, float), 0.0, 20.0, 3.2 * radius)
        if towards is not None:
            _, e1, e2 = _horizontal_axes(camera.up)
            d = np.asarray(towards, float) - target
            camera.azimuth = float(np.degrees(np.arctan2(d @ e2, d @ e1))) + 35.0
            camera.distance = max(camera.distance, 1.3 * float(np.linalg.norm(d)))
        return camera


def frustum(intrinsics, pose, depth: float) -> np.ndarray:
    """Projector centre and its image corners at ``depth`` along the axis: (5, 3) world points
    (pinhole; distortion is small at the corners for this purpose)."""
    w, h = intrinsics.width, intrinsics.height
    corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    rays = np.column_stack([(corners[:, 0] - intrinsics.cx) / intrinsics.fx,
                            (corners[:, 1] - intrinsics.cy) / intrinsics.fy, np.ones(4)])
    world = pose.position + depth * rays @ pose.rotation.T
    return np.vstack([pose.position, world])


def shade(normals: np.ndarray, towards_light: np.ndarray, ambient: float = 0.28) -> np.ndarray:
    """Two-sided Lambert intensity (n,) 0…1 for unit normals and a unit light direction."""
    return ambient + (1 - ambient) * np.abs(normals @ towards_light)


def splat(image: np.ndarray, xy: np.ndarray, depth: np.ndarray, colours: np.ndarray, radius: int) -> None:
    """Draw square splats of side ``2·radius − 1`` into ``image`` (h, w, 4) uint8; where
    splats overlap, the nearest (smallest depth) wins."""
    h, w = image.shape[:2]
    ok = np.all(np.isfinite(xy), axis=1)
    x0 = np.round(xy[ok, 0]).astype(np.int64)
    y0 = np.round(xy[ok, 1]).astype(np.int64)
    d0, c0 = depth[ok], colours[ok]
    offsets = [(dx, dy) for dy in range(1 - radius, radius) for dx in range(1 - radius, radius)]
    x = np.concatenate([x0 + dx for dx, _ in offsets])
    y = np.concatenate([y0 + dy for _, dy in offsets])
    d = np.tile(d0, len(offsets))
    c = np.tile(c0, (len(offsets), 1))
    inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
    flat, d, c = (y * w + x)[inside], d[inside], c[inside]
    order = np.lexsort((d, flat))
    keep = order[np.r_[True, flat[order][1:] != flat[order][:-1]]]
    pixels = image.reshape(-1, 4)
    pixels[flat[keep], :3] = c[keep]
    pixels[flat[keep], 3] = 255
