"""Data for the OpenGL 3D view (Qt-free numpy): the mesh as vertex buffers, the orbit
camera as a clip matrix, and per projector the textures and parameters of projective
texturing.

A projector's displayed frame goes onto the surface as two textures at the frame's
resolution: the 2D view's image (:func:`gui.model.imaging.compose`, overlay included) as
RGBA, alpha 0 off the object, and the ray distance of each pixel's hit from the
engine's own ray cast (+inf where a pixel hits nothing compensable). A fragment is
lit by the projector iff it projects into the image and its distance to the
projector's centre matches that pixel's hit distance (:data:`DEPTH_TOLERANCE_PX`,
widened on oblique faces): surfaces the engine found hidden stay dark, with no
shadow map of our own. :meth:`Projection.lights` is the shader's rule in numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colorstation.solve.frame import MASK_OFF
from colorstation.solve.pixels import scaled_intrinsics
from gui.model.imaging import compose
from gui.model.surface import frustum

# |range − hit distance| accepted, in pixel footprints (range / focal length), on top of
# tan(incidence) footprints: a point lies up to ~0.7 pixel beside its pixel's ray, so on an
# oblique face its range differs from the ray's hit by up to 0.7·tan(incidence) footprints
DEPTH_TOLERANCE_PX = 3.0
MIN_COS_INCIDENCE = 0.05  # caps the oblique allowance at 20 footprints (grazing faces)
NEAR_FRACTION = 1e-3  # near plane at this fraction of the far one when the eye is inside the scene


def mesh_buffers(mesh) -> tuple[np.ndarray, np.ndarray]:
    """Vertex data ``(n, 6) float32`` (position in scene units, unit normal) and triangle
    indices ``(m,) uint32`` of a mesh with ``vertices (V, 3)``, ``faces (F, 3)`` and optional
    ``vertex_normals (V, 3)``. Without vertex normals each face gets its own three vertices
    carrying the face normal (flat shading, as the engine's ray cast sees it)."""
    vertices = np.asarray(mesh.vertices, np.float64)
    faces = np.asarray(mesh.faces, np.int64)
    normals = getattr(mesh, "vertex_normals", None)
    if normals is not None:
        data = np.hstack([vertices, normals])
        return data.astype(np.float32), faces.reshape(-1).astype(np.uint32)
    corners = vertices[faces]  # (F, 3, 3)
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    face_normals = np.divide(cross, length, out=np.zeros_like(cross), where=length > 0)
    data = np.concatenate([corners, np.repeat(face_normals[:, None], 3, axis=1)], axis=2).reshape(-1, 6)
    return data.astype(np.float32), np.arange(len(data), dtype=np.uint32)


def clip_matrix(camera, width: int, height: int, points: np.ndarray) -> np.ndarray:
    """World → clip matrix (4, 4) float32, row-major, of :class:`gui.model.surface.OrbitCamera`
    ``camera`` in a ``width`` × ``height`` view (pixels): the same screen positions as
    ``camera.project``; near and far planes enclose ``points`` (n, 3), scene units."""
    eye, right, upv, forward = camera.basis()
    f = camera.focal_px(width, height)
    depth = (np.asarray(points, np.float64) - eye) @ forward
    far = max(float(depth.max(initial=0.0)) * 1.05, 1e-6)
    near = max(float(depth.min(initial=0.0)) * 0.95, far * NEAR_FRACTION)
    a, b = (far + near) / (far - near), -2 * far * near / (far - near)
    view = np.array([[*right, -right @ eye], [*upv, -upv @ eye], [*forward, -forward @ eye], [0, 0, 0, 1]])
    projection = np.array([[2 * f / width, 0, 0, 0], [0, 2 * f / height, 0, 0], [0, 0, a, b], [0, 0, 1, 0]])
    return (projection @ view).astype(np.float32)


def projector_images(solved, mode: str, XYZ_n, overlay: bool, de_max: float) -> tuple[np.ndarray, np.ndarray]:
    """The two textures of a :class:`gui.model.jobs.SolvedFrame`: the image of display ``mode``
    (as the 2D view shows it, with the out-of-gamut hatch and outline when ``overlay``) as
    ``(h, w, 4) uint8`` RGBA, alpha 0 off the object; and the hit distance ``(h, w) float32``
    (scene units) from ``solved.geometry``, +inf where the pixel hits nothing compensable."""
    frame, geometry = solved.frame, solved.geometry
    h, w = frame.mask.shape
    rgb = compose(frame, mode, XYZ_n, solved.job.scale, overlay, de_max)
    alpha = np.where(frame.mask == MASK_OFF, 0, 255).astype(np.uint8)
    distance = np.full(h * w, np.inf, np.float32)
    distance[geometry.index] = geometry.distance
    return np.dstack([rgb, alpha]), distance.reshape(h, w)


@dataclass(frozen=True)
class Projection:
    """How the frame's pixels map onto the world: pinhole with OpenCV distortion.

    ``device_from_world`` (3, 3) is Rᵀ of the pose the frame was solved at, ``centre`` (3,)
    its position (scene units); ``intrinsics`` (fx, fy, cx, cy) in pixels of the frame's
    own resolution (pixel centres at integer coordinates); ``distortion`` (k1, k2, p1, p2, k3).
    """

    device_from_world: np.ndarray
    centre: np.ndarray
    intrinsics: tuple[float, float, float, float]
    distortion: tuple[float, float, float, float, float]

    @classmethod
    def of(cls, spec_intrinsics, solved) -> Projection:
        """The projection of ``solved`` (a SolvedFrame), whose projector has full-resolution
        ``spec_intrinsics`` (:class:`colorstation.geometry.camera.Intrinsics`)."""
        intr = scaled_intrinsics(spec_intrinsics, solved.job.scale)
        pose = solved.job.pose
        return cls(
            pose.rotation.T.copy(),
            pose.position.copy(),
            (intr.fx, intr.fy, intr.cx, intr.cy),
            tuple(float(k) for k in intr.distortion),
        )

    def pixels(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (n, 2) and ray distance (n,) of world ``points`` (n, 3): the
        shader's mapping, in numpy; points behind the projector get NaN coordinates."""
        device = (np.asarray(points, np.float64) - self.centre) @ self.device_from_world.T
        with np.errstate(divide="ignore", invalid="ignore"):
            x, y = device[:, 0] / device[:, 2], device[:, 1] / device[:, 2]
        k1, k2, p1, p2, k3 = self.distortion
        r2 = x * x + y * y
        c = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * c + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * c + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        fx, fy, cx, cy = self.intrinsics
        uv = np.stack([fx * xd + cx, fy * yd + cy], axis=1)
        uv[device[:, 2] <= 0] = np.nan
        return uv, np.linalg.norm(device, axis=1)

    def lights(
        self, distance: np.ndarray, points: np.ndarray, normals: np.ndarray, tolerance: float = DEPTH_TOLERANCE_PX
    ) -> np.ndarray:
        """Which world ``points`` (n, 3) with unit ``normals`` (n, 3) the frame lights (n,)
        bool, by the shader's rule: the point falls in a pixel of ``distance`` (h, w), the
        hit-distance image, and its range is that pixel's hit distance within ``tolerance``
        + tan(incidence) footprints (the shader also skips pixels off the object, whose
        distance is +inf here anyway)."""
        uv, reach = self.pixels(points)
        h, w = distance.shape
        pixel = np.floor(np.clip(np.nan_to_num(uv, nan=-1.0), -1, max(w, h)) + 0.5).astype(np.int64)
        inside = (pixel[:, 0] >= 0) & (pixel[:, 0] < w) & (pixel[:, 1] >= 0) & (pixel[:, 1] < h)
        lit = np.zeros(len(uv), bool)
        u, v = pixel[inside].T
        ray = (np.asarray(points, np.float64)[inside] - self.centre) / reach[inside, None]
        cosine = np.maximum(np.abs(np.sum(ray * normals[inside], axis=1)), MIN_COS_INCIDENCE)
        allowed = (tolerance + np.sqrt(1 - cosine**2) / cosine) * reach[inside] / min(self.intrinsics[:2])
        lit[inside] = np.abs(reach[inside] - distance[v, u]) <= allowed
        return lit


def view_frustum(intrinsics, pose, median_distance: float | None, target: np.ndarray) -> np.ndarray:
    """The frustum (5, 3) world points the 3D views draw for a projector with full-resolution
    ``intrinsics`` at ``pose``: to the median hit distance of its frame on screen (scene
    units), or, without one, as far as the orbit camera's ``target`` (3,)."""
    if median_distance is None:
        median_distance = float(np.linalg.norm(np.asarray(target) - pose.position))
    return frustum(intrinsics, pose, median_distance)


def frustum_segments(corners: np.ndarray) -> np.ndarray:
    """Line vertices (16, 4) float32 of a frustum from :func:`gui.model.surface.frustum` (5, 3):
    per segment its two ends (x, y, z in scene units, then the distance along the segment,
    0 at its start, for dashes); four edges from the centre and the four sides of the image."""
    pairs = [(0, i) for i in range(1, 5)] + [(i, 1 + i % 4) for i in range(1, 5)]
    rows = []
    for a, b in pairs:
        rows += [[*corners[a], 0.0], [*corners[b], float(np.linalg.norm(corners[b] - corners[a]))]]
    return np.asarray(rows, np.float32)
