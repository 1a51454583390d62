"""First-hit ray casting against a :class:`Mesh`: Embree, and a numpy reference.

Both backends return the same :class:`Hits`. The surface normal follows
docs/formats.md: barycentric interpolation of the file's vertex normals where
the mesh has them, the face normal otherwise, always turned to the side the ray
comes from. Barycentrics follow Embree: hit = (1−u−v)·v0 + u·v1 + v·v2.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from colorstation.errors import SceneError
from colorstation.geometry.mesh import Mesh

# Rays per tile: embreex releases the GIL inside run() and numpy does in its
# array loops, so worker threads each cast and post-process tiles of this size.
EMBREE_TILE = 1 << 16
# Möller–Trumbore: |det| below this fraction of |e1|·|e2| means the ray is
# parallel to the triangle's plane (float64 rounding is ~1e-16).
PARALLEL_RTOL = 1e-12
# Ray × face pairs per numpy chunk: ~120 bytes of temporaries a pair, ~130 MB.
NUMPY_CHUNK_PAIRS = 1 << 20


@dataclass(frozen=True)
class Hits:
    """First intersections of n rays.

    Attributes
    ----------
    face : (n,) int64
        Face index hit, −1 on a miss.
    distance : (n,) float64
        Distance from the origin along the unit direction (scene units); inf on a miss.
    point : (n, 3) float64
        Hit point (scene units); NaN on a miss.
    normal : (n, 3) float64
        Unit surface normal on the ray's side; NaN on a miss.
    cos_incidence : (n,) float64
        −d·n clipped to 0…1; NaN on a miss.
    """

    face: np.ndarray
    distance: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    cos_incidence: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        """(n,) bool, True where the ray hit the mesh."""
        return self.face >= 0


def _rays(origins, directions) -> tuple[np.ndarray, np.ndarray]:
    """Check shapes; origins broadcast to the directions' (n, 3)."""
    d = np.asarray(directions, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != 3:
        raise SceneError(f"ray directions of shape {d.shape}", key="directions", expected="(n, 3)")
    o = np.asarray(origins, dtype=np.float64)
    if o.shape not in ((3,), (1, 3), d.shape):
        raise SceneError(
            f"ray origins of shape {o.shape} for {len(d)} rays", key="origins", expected=f"(3,) or ({len(d)}, 3)"
        )
    return np.broadcast_to(o, d.shape), d


def _unit(o, d) -> np.ndarray:
    """Unit directions (m, 3) of a tile, after checking that its rays are usable."""
    length = np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]
    if not (np.isfinite(d).all() and (length > 0).all() and np.isfinite(o).all()):
        raise SceneError(
            "rays must be finite with non-zero directions",
            key="origins/directions",
            expected="finite origins and directions",
        )
    return d / length


def _run_tiles(work, n: int, tile: int, threads: int) -> None:
    """Call ``work(slice)`` over [0, n) in tiles, on ``threads`` worker threads."""
    slices = [slice(i, min(i + tile, n)) for i in range(0, n, tile)]
    if threads == 1 or len(slices) <= 1:
        for s in slices:
            work(s)
        return
    with ThreadPoolExecutor(min(threads, len(slices))) as pool:
        list(pool.map(work, slices))  # re-raises a worker's exception


class _Caster:
    """What both backends share: castable faces and turning raw hits into :class:`Hits`."""

    def __init__(self, mesh: Mesh):
        self.mesh = mesh
        # Degenerate faces (zero normal) are left out: in float32 a sliver may catch rays.
        self._faces = np.flatnonzero(np.any(mesh.face_normals != 0, axis=1))
        # (F, 3, 3) normals of each face's corners: one contiguous gather per hit
        self._corner_normals = None if mesh.vertex_normals is None else mesh.vertex_normals[mesh.faces]

    def cast(self, origins, directions) -> Hits:
        """First hits of rays ``origins`` (n, 3) or (3,) along ``directions`` (n, 3)."""
        o, d = _rays(origins, directions)
        n = len(d)
        out = Hits(np.empty(n, np.int64), np.empty(n), np.empty((n, 3)), np.empty((n, 3)), np.empty(n))

        def work(s):
            d_unit = _unit(o[s], d[s])
            index, t, u, v = self._first_hits(o[s], d_unit)
            face = np.where(index >= 0, self._faces[np.maximum(index, 0)], -1)
            self._fill(out, s, o[s], d_unit, face, t, u, v)

        _run_tiles(work, n, *self._tiling())
        return out

    def _fill(self, out: Hits, s: slice, o, d, face, t, u, v) -> None:
        """Write the tile ``s`` of ``out``, computing every row and masking misses.

        o, d : (m, 3) origins and unit directions; face : (m,) int, −1 on a miss;
        t : (m,) distance; u, v : (m,) barycentrics of vertices 1 and 2.
        """
        hit = face >= 0
        f = np.where(hit, face, self._faces[0])  # any valid face for the masked rows
        t = np.where(hit, t, 0.0)
        Ng = np.take(self.mesh.face_normals, f, axis=0)
        if self._corner_normals is not None:
            C = np.take(self._corner_normals, f, axis=0)  # (m, 3, 3)
            u = np.asarray(u, np.float64)[:, None]
            v = np.asarray(v, np.float64)[:, None]
            N = C[:, 0] * (1.0 - u - v) + C[:, 1] * u + C[:, 2] * v
            # Shading normal on the same side of the surface as the face normal;
            # where it cancels out (opposite vertex normals) use the face normal.
            N *= np.where(np.einsum("ij,ij->i", N, Ng) < 0, -1.0, 1.0)[:, None]
            length = np.sqrt(np.einsum("ij,ij->i", N, N))[:, None]
            N = np.where(length > 1e-9, N / np.maximum(length, 1e-300), Ng)
        else:
            N = Ng
        # Turn to the side the ray comes from, judged by the geometric face normal.
        N = N * np.where(np.einsum("ij,ij->i", d, Ng) > 0, -1.0, 1.0)[:, None]
        miss = ~hit[:, None]
        out.face[s] = face
        out.distance[s] = np.where(hit, t, np.inf)
        out.point[s] = np.where(miss, np.nan, o + t[:, None] * d)
        out.normal[s] = np.where(miss, np.nan, N)
        out.cos_incidence[s] = np.where(hit, np.clip(-np.einsum("ij,ij->i", d, N), 0.0, 1.0), np.nan)


class EmbreeCaster(_Caster):
    """Embree 4 BVH over the mesh, built once; :meth:`cast` may run many times.

    Embree works in float32, so vertices and origins are re-centred on the
    mesh's bounding-box centre before the cast: float32 then resolves
    ~1e-7 of the mesh size wherever the mesh sits in the scene.

    Parameters
    ----------
    mesh : Mesh
    threads : int, optional
        Worker threads for :meth:`cast` (default: the CPUs available).
    """

    def __init__(self, mesh: Mesh, threads: int | None = None):
        from embreex import rtcore_scene  # imported here: the default raster caster needs no Embree
        from embreex.mesh_construction import TriangleMesh

        super().__init__(mesh)
        available = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
        self.threads = max(1, threads or available)
        self._centre = (mesh.vertices.min(axis=0) + mesh.vertices.max(axis=0)) / 2.0
        self._scene = rtcore_scene.EmbreeScene()
        TriangleMesh(
            scene=self._scene,
            vertices=np.ascontiguousarray(mesh.vertices - self._centre, dtype=np.float32),
            indices=np.ascontiguousarray(mesh.faces[self._faces], dtype=np.int32),
        )
        # run() commits the scene on first use; do it here, before threads share it.
        self._scene.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32))

    def _tiling(self):
        return EMBREE_TILE, self.threads

    def _first_hits(self, o, d):
        """Index into the castable faces (−1 miss), distance, u, v; (m,) each."""
        r = self._scene.run(
            np.ascontiguousarray(o - self._centre, dtype=np.float32),
            np.ascontiguousarray(d, dtype=np.float32),
            output=1,
        )
        return r["primID"].astype(np.int64), r["tfar"], r["u"], r["v"]


class NumpyCaster(_Caster):
    """Reference caster: Möller–Trumbore over all faces in float64, chunked.

    O(rays × faces); meant for tests and small meshes.
    """

    def __init__(self, mesh: Mesh):
        super().__init__(mesh)
        tri = mesh.vertices[mesh.faces[self._faces]]
        self._v0 = tri[:, 0]
        self._e1 = tri[:, 1] - tri[:, 0]
        self._e2 = tri[:, 2] - tri[:, 0]
        self._eps = PARALLEL_RTOL * (np.linalg.norm(self._e1, axis=1) * np.linalg.norm(self._e2, axis=1))

    def _tiling(self):
        return max(1, NUMPY_CHUNK_PAIRS // len(self._faces)), 1

    def _first_hits(self, o, d):
        """Nearest hit of m rays against every castable face; (m,) each, index −1 on a miss."""
        p = np.cross(d[:, None, :], self._e2[None])  # (m, F, 3)
        det = np.einsum("fj,mfj->mf", self._e1, p)
        ok = np.abs(det) > self._eps
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = o[:, None, :] - self._v0[None]
        u = np.einsum("mfj,mfj->mf", s, p) * inv
        q = np.cross(s, self._e1[None])
        v = np.einsum("mj,mfj->mf", d, q) * inv
        t = np.einsum("fj,mfj->mf", self._e2, q) * inv
        valid = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        t = np.where(valid, t, np.inf)
        best = np.argmin(t, axis=1)
        rows = np.arange(len(d))
        t_min = t[rows, best]
        return np.where(np.isfinite(t_min), best, -1), t_min, u[rows, best], v[rows, best]


def _raster_caster(mesh: Mesh):
    """:class:`~colorstation.geometry.raster.RasterCaster`, imported on use (it builds on this module)."""
    from colorstation.geometry.raster import RasterCaster

    return RasterCaster(mesh)


CASTERS = {"embree": EmbreeCaster, "numpy": NumpyCaster, "raster": _raster_caster}


def make_caster(mesh: Mesh, backend: str = "embree"):
    """A caster for ``mesh``: ``CASTERS[backend](mesh)``, with ``.cast(o, d) -> Hits``.

    Raises
    ------
    SceneError
        Unknown backend.
    """
    if backend not in CASTERS:
        raise SceneError(
            f"unknown ray-casting backend '{backend}'", key="backend", expected="one of " + ", ".join(CASTERS)
        )
    return CASTERS[backend](mesh)
