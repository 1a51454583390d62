"""The mesh cut into patches for the radiosity of interreflection (Siegl et al., seed 000).

Every mesh face is split into ``n_f²`` congruent sub-triangles (the
*patches*, the light sources of a bounce) whose corners form a triangular
lattice of ``(n_f + 1)(n_f + 2)/2`` *receivers* per face (the points where
the indirect irradiance is evaluated; a pixel interpolates the receivers of
its sub-triangle linearly). ``n_f`` makes the patches' edges at most ``h``,
``h/2`` near a crease (a face with a face of another orientation within 2h),
where the indirect light changes fastest.

Patch faces are two-sided in the file but light one side here: the side
that faces the scene's projectors (the outside of a mock-up), so a mesh
whose winding is inconsistent still gets one orientation per face.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy.spatial import cKDTree

# Patch edge h as a share of the mesh's bounding-box diagonal.
PATCHES_PER_DIAGONAL = 24
# Normals further apart than this (degrees) make a crease, refined to h/2.
CREASE_DEGREES = 30.0
# Receivers sit this share of h inside their face: on a face's edge a receiver
# would lie in the plane of the face across a crease and see it edge-on (form
# factor 0), where the irradiance just inside the face is the limit wanted.
RECEIVER_INSET = 1e-3
# A mesh cut finer than this many patches is coarsened (h doubled) until it fits;
# form factors grow as patches × receivers.
MAX_PATCHES = 6000


@dataclass(frozen=True)
class Patches:
    """Patches and receivers of a mesh.

    Attributes
    ----------
    h : patch edge length aimed at (scene units)
    level : (F,) int64 n_f of each face
    receiver_offset : (F + 1,) int64 first receiver of each face
    patch_offset : (F + 1,) int64 first patch of each face
    receiver_point : (R, 3) lattice points, world (scene units), RECEIVER_INSET·h inside their face
    receiver_normal : (R, 3) unit normal of the face, lit side
    receiver_face : (R,) int64
    receiver_patch : (R,) int64 a patch the receiver is a corner of (its visibility)
    triangle : (P, 3, 3) patch corners, world
    centroid : (P, 3); normal : (P, 3) unit, lit side; area : (P,) scene units²
    patch_face : (P,) int64
    frames : (F, 4, 3) face frames for locating hits (:func:`face_frames`)
    """

    h: float
    level: np.ndarray
    receiver_offset: np.ndarray
    patch_offset: np.ndarray
    receiver_point: np.ndarray
    receiver_normal: np.ndarray
    receiver_face: np.ndarray
    receiver_patch: np.ndarray
    triangle: np.ndarray
    centroid: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    patch_face: np.ndarray
    frames: np.ndarray

    @property
    def n_patches(self) -> int:
        return len(self.area)

    @property
    def n_receivers(self) -> int:
        return len(self.receiver_face)


def lit_normals(vertices: np.ndarray, faces: np.ndarray, face_normals: np.ndarray, eyes: np.ndarray) -> np.ndarray:
    """Face normals (F, 3) turned toward the projectors ``eyes`` (m, 3) (the side they light)."""
    centroid = vertices[faces].mean(axis=1)
    to_eye = eyes[None, :, :] - centroid[:, None, :]
    to_eye /= np.linalg.norm(to_eye, axis=2, keepdims=True)
    side = np.einsum("fj,fmj->f", face_normals, to_eye)
    return np.where(side[:, None] < 0, -face_normals, face_normals)


def _crease_faces(centroid: np.ndarray, normal: np.ndarray, radius: float) -> np.ndarray:
    """(F,) bool: faces with a face of a different orientation within ``radius``."""
    tree = cKDTree(centroid)
    limit = np.cos(np.radians(CREASE_DEGREES))
    near = np.zeros(len(centroid), dtype=bool)
    for f, others in enumerate(tree.query_ball_point(centroid, radius)):
        near[f] = bool(np.any(normal[others] @ normal[f] < limit))
    return near


def _levels(tri: np.ndarray, h: float, crease: np.ndarray) -> np.ndarray:
    edge = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    return np.maximum(1, np.ceil(edge / np.where(crease, h / 2, h))).astype(np.int64)


def build_patches(vertices: np.ndarray, faces: np.ndarray, face_normals: np.ndarray, eyes: np.ndarray) -> Patches:
    """Cut a mesh (vertices (V, 3), faces (F, 3), face normals (F, 3)) into patches lit from ``eyes`` (m, 3)."""
    tri = vertices[faces].astype(np.float64)
    normal = lit_normals(vertices, faces, face_normals, np.atleast_2d(eyes))
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    h = diagonal / PATCHES_PER_DIAGONAL
    centroid = tri.mean(axis=1)
    while True:
        crease = _crease_faces(centroid, normal, 2 * h)
        level = _levels(tri, h, crease)
        if int(np.sum(level**2)) <= MAX_PATCHES or np.all(level == 1):
            break
        h *= 2
    n_rec = (level + 1) * (level + 2) // 2
    receiver_offset = np.concatenate([[0], np.cumsum(n_rec)])
    patch_offset = np.concatenate([[0], np.cumsum(level**2)])
    arrays = list(_fill(tri, normal, level, receiver_offset, patch_offset))
    face = arrays[2]
    inward = centroid[face] - arrays[0]
    length = np.linalg.norm(inward, axis=1, keepdims=True)
    arrays[0] = arrays[0] + RECEIVER_INSET * h * inward / np.maximum(length, 1e-300)
    return Patches(h, level, receiver_offset, patch_offset, *arrays, face_frames(vertices, faces))


@numba.njit(cache=True)
def up_index(i, j, n):
    """Local index of the upright sub-triangle (i, j), i + j ≤ n − 1."""
    return i * n - i * (i - 1) // 2 + j


@numba.njit(cache=True)
def down_index(i, j, n):
    """Local index of the inverted sub-triangle (i, j), i + j ≤ n − 2."""
    return n * (n + 1) // 2 + i * (n - 1) - i * (i - 1) // 2 + j


@numba.njit(cache=True)
def lattice_index(i, j, n):
    """Local index of lattice point (i, j), i + j ≤ n."""
    return i * (n + 1) - i * (i - 1) // 2 + j


@numba.njit(cache=True)
def _fill(tri, normal, level, receiver_offset, patch_offset):
    """The receivers' and patches' arrays of :class:`Patches`."""
    R = receiver_offset[-1]
    P = patch_offset[-1]
    r_point = np.empty((R, 3))
    r_normal = np.empty((R, 3))
    r_face = np.empty(R, np.int64)
    r_patch = np.empty(R, np.int64)
    p_tri = np.empty((P, 3, 3))
    p_face = np.empty(P, np.int64)
    for f in range(tri.shape[0]):
        n = level[f]
        A = tri[f, 0]
        eB = (tri[f, 1] - A) / n
        eC = (tri[f, 2] - A) / n
        for i in range(n + 1):
            for j in range(n + 1 - i):
                r = receiver_offset[f] + lattice_index(i, j, n)
                r_point[r] = A + i * eB + j * eC
                r_normal[r] = normal[f]
                r_face[r] = f
                ii, jj = i, j
                if ii + jj > n - 1:
                    if ii > 0:
                        ii -= 1
                    else:
                        jj -= 1
                r_patch[r] = patch_offset[f] + up_index(ii, jj, n)
        for i in range(n):
            for j in range(n - i):
                p = patch_offset[f] + up_index(i, j, n)
                p_tri[p, 0] = A + i * eB + j * eC
                p_tri[p, 1] = A + (i + 1) * eB + j * eC
                p_tri[p, 2] = A + i * eB + (j + 1) * eC
                p_face[p] = f
                if i + j <= n - 2:
                    q = patch_offset[f] + down_index(i, j, n)
                    p_tri[q, 0] = A + (i + 1) * eB + j * eC
                    p_tri[q, 1] = A + (i + 1) * eB + (j + 1) * eC
                    p_tri[q, 2] = A + i * eB + (j + 1) * eC
                    p_face[q] = f
    centroid = np.empty((P, 3))
    p_normal = np.empty((P, 3))
    area = np.empty(P)
    for p in range(P):
        for k in range(3):
            centroid[p, k] = (p_tri[p, 0, k] + p_tri[p, 1, k] + p_tri[p, 2, k]) / 3.0
        c = np.cross(p_tri[p, 1] - p_tri[p, 0], p_tri[p, 2] - p_tri[p, 0])
        area[p] = 0.5 * np.sqrt(c[0] ** 2 + c[1] ** 2 + c[2] ** 2)
        p_normal[p] = normal[p_face[p]]
    return r_point, r_normal, r_face, r_patch, p_tri, centroid, p_normal, area, p_face


def face_frames(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per face (F, 4, 3): corner A, edges B − A and C − A, and the inverse Gram matrix (a22, −a12, a11)/det.

    Locating a hit in its face is then a few multiplications (no per-pixel arrays).
    """
    tri = vertices[faces].astype(np.float64)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    a11, a12, a22 = (np.einsum("ij,ij->i", x, y) for x, y in ((e1, e1), (e1, e2), (e2, e2)))
    det = a11 * a22 - a12 * a12
    inv = np.where(det[:, None] > 0, np.column_stack([a22, -a12, a11]) / np.where(det > 0, det, 1)[:, None], 0.0)
    return np.ascontiguousarray(np.stack([tri[:, 0], e1, e2, inv], axis=1))


@numba.njit(cache=True)
def _locate(x, frame, n):
    """Lattice coordinates (i, j, fx, fy) of point x (3,) in a face (its frame (4, 3)) cut n times."""
    d0 = x[0] - frame[0, 0]
    d1 = x[1] - frame[0, 1]
    d2 = x[2] - frame[0, 2]
    b1 = d0 * frame[1, 0] + d1 * frame[1, 1] + d2 * frame[1, 2]
    b2 = d0 * frame[2, 0] + d1 * frame[2, 1] + d2 * frame[2, 2]
    s = frame[3, 0] * b1 + frame[3, 1] * b2
    t = frame[3, 1] * b1 + frame[3, 2] * b2
    s = min(max(s, 0.0), 1.0)
    t = min(max(t, 0.0), 1.0 - s)
    xs = s * n
    ys = t * n
    i = min(int(xs), n - 1)
    j = min(int(ys), n - 1 - i)
    return i, j, xs - i, ys - j


@numba.njit(parallel=True, cache=True)
def interpolate_receivers(face, point, frames, level, receiver_offset, values):
    """Values (n, c) at hits (face (n,) int64, point (n, 3)) from receiver values (R, c), linear per sub-triangle.

    frames : (F, 4, 3) from :func:`face_frames`; level, receiver_offset as in :class:`Patches`.
    """
    n_hits = face.shape[0]
    out = np.empty((n_hits, values.shape[1]))
    for h in numba.prange(n_hits):
        f = face[h]
        n = level[f]
        i, j, fx, fy = _locate(point[h], frames[f], n)
        base = receiver_offset[f]
        if fx + fy <= 1.0:
            r0, w0 = base + lattice_index(i, j, n), 1.0 - fx - fy
            r1, w1 = base + lattice_index(i + 1, j, n), fx
            r2, w2 = base + lattice_index(i, j + 1, n), fy
        else:
            r0, w0 = base + lattice_index(i + 1, j + 1, n), fx + fy - 1.0
            r1, w1 = base + lattice_index(i + 1, j, n), 1.0 - fy
            r2, w2 = base + lattice_index(i, j + 1, n), 1.0 - fx
        for c in range(values.shape[1]):
            out[h, c] = w0 * values[r0, c] + w1 * values[r1, c] + w2 * values[r2, c]
    return out


def interpolate_receivers_reference(face, point, frames, level, receiver_offset, values):
    """numpy reference of :func:`interpolate_receivers` (barycentrics by least squares per hit)."""
    out = np.empty((len(face), values.shape[1]))
    for h, (f, x) in enumerate(zip(face, point)):
        n = int(level[f])
        A, e1, e2 = frames[f, 0], frames[f, 1], frames[f, 2]
        (s, t), *_ = np.linalg.lstsq(np.column_stack([e1, e2]), x - A, rcond=None)
        s = min(max(s, 0.0), 1.0)
        t = min(max(t, 0.0), 1.0 - s)
        i, j = min(int(s * n), n - 1), 0
        j = min(int(t * n), n - 1 - i)
        fx, fy = s * n - i, t * n - j
        if fx + fy <= 1.0:
            corners = [((i, j), 1 - fx - fy), ((i + 1, j), fx), ((i, j + 1), fy)]
        else:
            corners = [((i + 1, j + 1), fx + fy - 1), ((i + 1, j), 1 - fy), ((i, j + 1), 1 - fx)]
        out[h] = sum(w * values[receiver_offset[f] + lattice_index(a, b, n)] for (a, b), w in corners)
    return out


@numba.njit(cache=True)
def patch_of_hits(face, point, frames, level, patch_offset):
    """The patch (n,) int64 that each hit (face (n,), point (n, 3)) lies in; frames from :func:`face_frames`."""
    out = np.empty(face.shape[0], np.int64)
    for h in range(face.shape[0]):
        f = face[h]
        n = level[f]
        i, j, fx, fy = _locate(point[h], frames[f], n)
        local = up_index(i, j, n) if (fx + fy <= 1.0 or i + j > n - 2) else down_index(i, j, n)
        out[h] = patch_offset[f] + local
    return out
