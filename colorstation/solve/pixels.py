"""Per-pixel geometry of a projector pose: what each pixel hits (by ray casting)."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from colorstation.geometry.camera import Intrinsics, pixel_rays
from colorstation.poses import Pose
from colorstation.solve.kernels import compact_hits, gather_hits


@dataclass(frozen=True)
class PixelGeometry:
    """What the pixels of one projector pose hit.

    Pixels are flattened row-major (index v·width + u). Arrays over the
    ``n`` pixels that hit a face of a material are indexed by ``index`` and
    sorted by material, so :meth:`material_slice` is a view, not a copy.

    Attributes
    ----------
    width, height : image size in pixels
    index : (n,) int64 flat pixel indices with a compensable hit
    material : (n,) int64 index into Scene.material_names
    distance : (n,) d_q in scene units
    cos_incidence : (n,) −r_qᵀ n_q
    normal : (n, 3) unit normal facing the projector
    point : (n, 3) hit points, world (scene units)
    occluded : (m,) int64 flat indices that hit a face of no material
    cast_ms : time spent ray casting and keeping the compensable hits
    pose : the projector pose cast from
    face : (n,) int64 mesh face of each hit (None where a caller built the geometry without it)
    """

    width: int
    height: int
    index: np.ndarray
    material: np.ndarray
    distance: np.ndarray
    cos_incidence: np.ndarray
    normal: np.ndarray
    point: np.ndarray
    occluded: np.ndarray
    cast_ms: float
    pose: Pose | None = None
    face: np.ndarray | None = None

    @property
    def size(self) -> int:
        return self.width * self.height

    def material_slice(self, k: int) -> slice:
        """The range of the per-hit arrays that belong to material ``k``."""
        lo, hi = np.searchsorted(self.material, [k, k + 1])
        return slice(int(lo), int(hi))

    def subset(self, keep: np.ndarray) -> PixelGeometry:
        """The same geometry restricted to the ``keep`` (n,) bool pixels (order kept)."""
        return replace(
            self,
            index=self.index[keep],
            material=self.material[keep],
            distance=self.distance[keep],
            cos_incidence=self.cos_incidence[keep],
            normal=self.normal[keep],
            point=self.point[keep],
            face=None if self.face is None else self.face[keep],
        )


def scaled_intrinsics(intr: Intrinsics, scale: float) -> Intrinsics:
    """Intrinsics of the same lens at ``scale`` × the resolution (preview images).

    Pixel centres sit at integer coordinates, so the principal point maps as
    ``(c + 0.5)·s − 0.5``.
    """
    if scale == 1:
        return intr
    width = max(1, int(round(intr.width * scale)))
    height = max(1, int(round(intr.height * scale)))
    sx, sy = width / intr.width, height / intr.height
    return Intrinsics(
        width,
        height,
        intr.fx * sx,
        intr.fy * sy,
        (intr.cx + 0.5) * sx - 0.5,
        (intr.cy + 0.5) * sy - 0.5,
        tuple(intr.distortion),
    )


def cast_pixels(caster, face_material: np.ndarray, intr: Intrinsics, pose: Pose) -> PixelGeometry:
    """Ray cast every pixel of ``intr`` from ``pose`` and keep the compensable hits.

    A caster with ``cast_image(intr, pose, select)`` (the raster caster)
    computes the whole frame itself, into buffers it reuses, and this keeps
    only the compensable hits of it; any other gets the rays of ``pixel_rays``.
    """
    face_material = np.ascontiguousarray(face_material, dtype=np.int64)
    n_materials = int(face_material.max()) + 1 if face_material.size else 0
    t0 = time.perf_counter()

    def keep(hits):
        index, occluded = compact_hits(hits.face, face_material, hits.cos_incidence, n_materials)
        gathered = gather_hits(
            index, hits.face, face_material, hits.distance, hits.cos_incidence, hits.normal, hits.point
        )
        return index, occluded, (*gathered, hits.face.take(index))

    if hasattr(caster, "cast_image"):
        index, occluded, gathered = caster.cast_image(intr, pose, keep)
        cast_ms = (time.perf_counter() - t0) * 1e3
    else:
        origins, directions = pixel_rays(intr, pose)
        hits = caster.cast(origins, directions)
        cast_ms = (time.perf_counter() - t0) * 1e3
        index, occluded, gathered = keep(replace(hits, face=np.ascontiguousarray(hits.face, dtype=np.int64)))
    material, distance, cos_incidence, normal, point, face = gathered
    return PixelGeometry(
        intr.width, intr.height, index, material, distance, cos_incidence, normal, point, occluded, cast_ms, pose, face
    )
