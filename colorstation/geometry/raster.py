"""Exact primary visibility of a pinhole projector by rasterisation: :class:`RasterCaster`.

A pixel's ray ``s·q``, with ``q = (x, y, 1)`` its undistorted normalised
coordinate (the same one :func:`~colorstation.geometry.camera.pixel_rays`
rotates), hits a triangle iff ``q`` lies in the cone of the triangle's
device-frame vertices: for vertices in front of the lens that is the triangle's
perspective projection on z = 1. Testing each pixel's own ``q`` (cached per
:class:`Intrinsics`) makes this exact with lens distortion too; only the
pixel range to scan per triangle uses the distorted image, and that range is
a proven superset (:func:`raster_kernels.setup_triangles`: bounding box of
the distorted footprint corners widened by the distortion's curvature bound
times half the footprint's squared size — ~2e-3 px for a 3 px triangle at
the image edge under k1 = −0.1 and f = 1650 px — plus ``RANGE_GUARD_PX``).
Triangles with vertices on or behind the lens plane need no fallback (and
none is taken): their footprint is the image's ``q`` box clipped by the three
edge half-planes of the cone, which is exact for any vertex depth. The
z-buffer compares the true ray distance ``s·|q|``.

Hits follow :mod:`colorstation.geometry.raycast` (barycentric vertex normals,
Embree's corner weights, normal turned to the ray, misses −1 / inf / NaN), in
float64 throughout; Embree itself is float32, so the two agree on the face
except within ~1e-7 of the triangle size from a shared edge.
"""

from __future__ import annotations

import threading
import time
from functools import cached_property, lru_cache
from pathlib import Path

import numba
import numpy as np

from colorstation.geometry import raster_kernels as kernels
from colorstation.geometry.camera import Intrinsics, pixel_coordinates, pixel_rays, undistort_normalized
from colorstation.geometry.mesh import Mesh
from colorstation.geometry.raycast import EmbreeCaster, Hits
from colorstation.poses import Pose

BAND_ROWS = 16
"""Image rows per parallel work unit; ~66 bands at 1050 rows balance 2–16 threads."""
RANGE_GUARD_PX = 1e-3
"""Pixels added on each side of a triangle's scan range. Covers float64 rounding
of projection, clipping and distortion (≤ 1e-9 px at |q| ≲ 10) and the
undistortion tolerance (camera.UNDISTORT_TOL = 1e-12 normalised, ~1e-9 px)."""


@lru_cache(maxsize=4)
def undistorted_grid(intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Undistorted normalised coordinates of every pixel, cached read-only.

    Returns
    -------
    q : (3, width·height) float64
        x and y on z = 1 of pixel centres, and |q| = √(x² + y² + 1),
        row-major (index v·width + u).
    box : (4,) float64
        x_min, x_max, y_min, y_max of ``q``.
    """
    uv = pixel_coordinates(intr)
    x, y = undistort_normalized(intr.distortion, (uv[:, 0] - intr.cx) / intr.fx, (uv[:, 1] - intr.cy) / intr.fy)
    q = np.stack([x, y, np.sqrt(x * x + y * y + 1.0)])
    box = np.array([x.min(), x.max(), y.min(), y.max()])
    q.setflags(write=False)
    box.setflags(write=False)
    return q, box


def raster_lens(intr: Intrinsics) -> tuple:
    """The lens as ``raster_kernels.setup_triangles`` takes it: distortion (5,), K (4,) fx fy cx cy,
    box (4,) of the undistorted pixel coordinates, width, height, and the range guard in px."""
    _, box = undistorted_grid(intr)
    K = np.array([intr.fx, intr.fy, intr.cx, intr.cy])
    return np.array(intr.distortion, dtype=np.float64), K, np.asarray(box), intr.width, intr.height, RANGE_GUARD_PX


class RasterCaster:
    """Whole-frame first hits of a pinhole by z-buffered rasterisation (numba).

    :meth:`cast_image` is the fast path for every pixel of an image;
    :meth:`cast` takes arbitrary rays through an internal :class:`EmbreeCaster`
    (built on first use), so this is a drop-in caster.

    Parameters
    ----------
    mesh : Mesh
        Degenerate faces (zero normal) are never hit, as in the ray casters.
    """

    def __init__(self, mesh: Mesh):
        self.mesh = mesh
        self._vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        self._faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        self._castable = np.ascontiguousarray(np.any(mesh.face_normals != 0, axis=1))
        self._has_vn = mesh.vertex_normals is not None
        n_faces = len(self._faces)
        # (F, 12): face normal, vertex normals of corners 0, 1, 2 (zero without them)
        self._normals = np.zeros((n_faces, 12))
        self._normals[:, :3] = mesh.face_normals
        if self._has_vn:
            self._normals[:, 3:] = mesh.vertex_normals[mesh.faces].reshape(n_faces, 9)
        # per-frame scratch, reused: (F, 9) edge functions, (F,) |det|, (F, 4) pixel ranges
        self._edges = np.empty((n_faces, 9))
        self._absdet = np.empty(n_faces)
        self._ranges = np.empty((n_faces, 4), np.int64)
        self._device = np.empty_like(self._vertices)
        self._hits: Hits | None = None  # whole-frame hits of cast_image(select=…)
        self._scratch = threading.Lock()  # one frame at a time uses the scratch

    def raster_arrays(self) -> tuple:
        """(vertices (V, 3), faces (F, 3) int64, castable (F,) bool, normals (F, 12), has_vn): the mesh as
        the raster kernels take it (``normals``: face normal, then the corners' vertex normals)."""
        return self._vertices, self._faces, self._castable, self._normals, self._has_vn

    @cached_property
    def _embree(self) -> EmbreeCaster:
        return EmbreeCaster(self.mesh)

    def cast(self, origins, directions) -> Hits:
        """First hits of arbitrary rays ``origins`` (n, 3) or (3,), ``directions`` (n, 3) (Embree)."""
        return self._embree.cast(origins, directions)

    def cast_image(self, intr: Intrinsics, pose: Pose, select=None):
        """First hits of every pixel of ``intr`` seen from ``pose``.

        Parameters
        ----------
        intr : Intrinsics
        pose : Pose
            World-from-device pose (position in scene units).
        select : callable(Hits) -> anything, optional
            What the caller keeps of the frame. With it the Hits live in
            buffers reused from frame to frame (a 1400×1050 frame's are ~94 MB,
            whose fresh pages cost more than the gather) and are valid only
            during the call; ``cast_image`` returns ``select(hits)``.

        Returns
        -------
        Hits
            (width·height,) rows, row-major (index v·width + u): the rays of
            ``pixel_rays(intr, pose)``; or ``select(hits)``.
        """
        q, _ = undistorted_grid(intr)
        R = np.ascontiguousarray(pose.rotation, dtype=np.float64)
        C = np.ascontiguousarray(pose.position, dtype=np.float64)
        n = intr.n_pixels
        with self._scratch:
            if select is None:
                return self._cast_image(intr, q, R, C, _new_hits(n))
            if self._hits is None or self._hits.face.shape[0] != n:
                self._hits = _new_hits(n)
            return select(self._cast_image(intr, q, R, C, self._hits))

    def _cast_image(self, intr, q, R, C, hits: Hits) -> Hits:
        """:meth:`cast_image` into ``hits`` on the scratch arrays, pose as R (3, 3), C (3,)."""
        kernels.device_vertices(self._vertices, R, C, self._device)
        lens = raster_lens(intr)
        kernels.setup_triangles(
            self._device, self._faces, self._castable, *lens, self._edges, self._absdet, self._ranges
        )
        n_bands = -(-intr.height // BAND_ROWS)
        start, items = kernels.band_lists(self._ranges, BAND_ROWS, n_bands)
        with numba.parallel_chunksize(1):
            kernels.raster_bands(
                start,
                items,
                self._ranges,
                self._edges,
                self._absdet,
                q,
                intr.width,
                intr.height,
                BAND_ROWS,
                R,
                C,
                self._normals,
                self._has_vn,
                hits.face,
                hits.distance,
                hits.point,
                hits.normal,
                hits.cos_incidence,
            )
        return hits


def _new_hits(n: int) -> Hits:
    return Hits(np.empty(n, np.int64), np.empty(n), np.empty((n, 3)), np.empty((n, 3)), np.empty(n))


def bench_raster(repeats: int = 5) -> dict:
    """Time Embree against the raster caster on one full demo frame.

    The demo door (measurements/demo/door.obj, 34 000 faces) subdivided once
    (136 000 faces, interpolated vertex normals), seen from the demo pose at
    1400×1050 with a 1650 px focal length. Embree is timed as the engine used
    it (``pixel_rays`` + ``cast``), the raster caster as ``cast_image``; both
    after one warm-up call (numba compilation, undistortion and BVH caches).

    Returns
    -------
    dict
        ``faces``, ``pixels``; ``embree_ms``, ``raster_ms`` (wall-clock) and
        ``embree_cpu_ms``, ``raster_cpu_ms`` (CPU time of all threads, which a
        busy machine disturbs less), medians over ``repeats``;
        ``face_agreement`` (share of pixels with the same face).
    """
    import trimesh

    from colorstation.geometry.mesh import load_mesh, mesh_from_arrays
    from colorstation.poses import load_pose

    demo = Path(__file__).resolve().parents[2] / "measurements" / "demo"
    door = load_mesh(demo / "door.obj")
    vertices, faces, attributes = trimesh.remesh.subdivide(
        door.vertices, door.faces, vertex_attributes={"normal": door.vertex_normals}
    )
    normals = attributes["normal"] / np.linalg.norm(attributes["normal"], axis=1, keepdims=True)
    mesh = mesh_from_arrays(vertices, faces, vertex_normals=normals)
    intr = Intrinsics(1400, 1050, 1650.0, 1650.0, 699.5, 524.5)
    pose = load_pose(demo / "pose.json")
    embree, raster = EmbreeCaster(mesh), RasterCaster(mesh)

    def timed(run):
        result = run()
        wall, cpu = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            run()
            wall.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.process_time() - c0) * 1e3)
        return result, float(np.median(wall)), float(np.median(cpu))

    ref, embree_ms, embree_cpu_ms = timed(lambda: embree.cast(*pixel_rays(intr, pose)))
    hits, raster_ms, raster_cpu_ms = timed(lambda: raster.cast_image(intr, pose))
    return {
        "faces": int(mesh.n_faces),
        "pixels": intr.n_pixels,
        "embree_ms": embree_ms,
        "raster_ms": raster_ms,
        "embree_cpu_ms": embree_cpu_ms,
        "raster_cpu_ms": raster_cpu_ms,
        "face_agreement": float(np.mean(ref.face == hits.face)),
    }


if __name__ == "__main__":
    print(bench_raster())
