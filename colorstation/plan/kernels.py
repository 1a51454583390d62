"""Fused in-gamut scoring of many projector poses in one parallel call (numba).

Per pose, the steps ``compensate`` takes for a frame, fused and stripped of
what an in-gamut share does not need: the raster caster's own kernels
(:mod:`colorstation.geometry.raster_kernels`: device vertices,
``setup_faces``, ``raster_rows`` over the whole frame), the compensable hits
(``solve.kernels.compact_hits``), each hit's surface area
(:func:`colorstation.plan.score.pixel_areas`), its transported target per
variant (eq. 15–16, as ``solve.kernels.transported_targets_kernel``) and the
exact inversion's containment test (``invert.numba_backend.locate``, eq. 7).
For the LUT method a pixel is in gamut exactly when ``solve_frame`` marks it
so, and its drive, fallback and prediction do not change that, so they are
not computed. Poses run in parallel, each chunk of poses on its own scratch.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from colorstation.geometry.raster_kernels import raster_rows, setup_faces
from colorstation.invert.numba_backend import locate
from colorstation.solve.kernels import compact_hits


@nb.njit(cache=True)
def transported_target(c_up, cos, d, floor_ratio, A0, A1, A2, X0, X1, X2):
    """Eq. 15–16 of one hit: (XYZ_des − XYZ_amb) / g in LUT_k space, three floats.

    c_up : n·up of the hit's normal; cos : −r·n; d : ray distance (scene units);
    A0…A2 : cd/m², the material under E_up; X0…X2 : cd/m², desired XYZ. The
    arithmetic of ``solve.kernels.transported_targets_kernel``, term by term,
    compiled without contraction as that one is.
    """
    w = 0.5 * (1.0 + c_up) + floor_ratio * 0.5 * (1.0 - c_up)
    g = cos / (np.pi * d * d)
    return (X0 - w * A0) / g, (X1 - w * A1) / g, (X2 - w * A2) / g


@nb.njit(cache=True, parallel=True, fastmath={"contract"})
def score_poses(
    R,
    C,
    mesh,
    lens,
    q,
    room,
    ambient,
    desired,
    wanted,
    gamut,
    bins,
    scratch,
    lit,
    shown,
):
    """Lit and in-gamut surface area of every pose, in parallel over chunks of poses.

    Parameters
    ----------
    R : (P, 3, 3) world-from-device rotations; C : (P, 3) lens positions (scene units)
    mesh : (vertices (V, 3), faces (F, 3) int64, castable (F,) bool, normals (F, 12) as
        ``raster_bands``' ``normals``, has_vn bool, face_material (F,) int64, −1: none)
    lens : (distortion (5,), K (4,) fx fy cx cy, box (4,), width, height, guard px)
    q : (3, width·height) undistorted normalised pixel coordinates and |q| (``raster.undistorted_grid``)
    room : (up (3,), floor_ratio, cos_floor) — the ambient model and ``score.COS_FLOOR``
    ambient : (K, 3) cd/m² each material under E_up
    desired : (n_v, K, 3) cd/m² desired XYZ of each variant and material (after eq. 6);
    wanted : (n_v, K) bool, the variant colours the material
    gamut : (packed (T, 24), exclusive (T,), neighbours (T, 4) int32, offsets (K + 1,) int64):
        the materials' TetraLUTs one after another, tetrahedra of material k at
        offsets[k] … offsets[k + 1] − 1 (neighbours local to their material)
    bins : (P_bin (K, 3, 3), origin (K, 3), lo (K, 3), fine_scale (K, 3), fine_to_bin
        (K, 3, N_FINE) int32, shape (K, 3) int64, start (·,) int32, start_offsets (K + 1,),
        tetra (·,) int32, tetra_offsets (K + 1,), eps, shortcut): the materials' BinIndex, concatenated
    scratch : (device (S, V, 3), edges (S, F, 9), absdet (S, F), ranges (S, F, 4) int64,
        order (S, F) int64, face (S, N) int64, distance (S, N), point (S, N, 3),
        normal (S, N, 3), cos (S, N)): one set per chunk of poses, S chunks
    lit : (P,) out, scene units² lit (compensable hits)
    shown : (P, n_v) out, scene units² of those in gamut for each variant
    """
    vertices, faces, castable, normals, has_vn, face_material = mesh
    dist, K, box, width, height, guard = lens
    device, edges, absdet, ranges, order, face, distance, point, normal, cos = scratch
    n_poses = R.shape[0]
    n_chunks = min(n_poses, device.shape[0])
    for c in nb.prange(n_chunks):
        for p in range(c * n_poses // n_chunks, (c + 1) * n_poses // n_chunks):
            Rp, Cp = R[p], C[p]
            dv = device[c]
            for i in range(vertices.shape[0]):  # world to device frame, as raster_kernels.device_vertices
                x, y, z = vertices[i, 0] - Cp[0], vertices[i, 1] - Cp[1], vertices[i, 2] - Cp[2]
                for j in range(3):
                    dv[i, j] = x * Rp[0, j] + y * Rp[1, j] + z * Rp[2, j]
            rg = ranges[c]
            setup_faces(
                0, faces.shape[0], dv, faces, castable, dist, K, box, width, height, guard, edges[c], absdet[c], rg
            )
            m = 0
            for f in range(faces.shape[0]):
                if rg[f, 2] <= rg[f, 3] and rg[f, 0] <= rg[f, 1]:
                    order[c, m] = f
                    m += 1
            hits = (face[c], distance[c], point[c], normal[c], cos[c])
            raster_rows(order[c, :m], rg, edges[c], absdet[c], q, width, 0, height, Rp, Cp, normals, has_vn, hits)
            lit[p], area = _areas(hits, face_material, q, K, room, ambient, desired, wanted, gamut, bins)
            shown[p, :] = area


@nb.njit(inline="always", fastmath={"contract"})  # inlined: in the parallel loop's body it runs ~7× faster
def _areas(hits, face_material, q, K, room, ambient, desired, wanted, gamut, bins):
    """(lit area, (n_v,) in-gamut area) of one pose's whole-frame ``hits`` (face, distance, point, normal,
    cos_incidence; see :func:`score_poses`)."""
    face, distance, _, normal, cos = hits
    up, floor_ratio, cos_floor = room
    packed, exclusive, neighbours, offsets = gamut
    P_bin, origin, lo, fine_scale, fine_to_bin, shape, start, start_off, tetra, tetra_off, eps, shortcut = bins
    n_k, n_v = ambient.shape[0], desired.shape[0]
    index, _ = compact_hits(face, face_material, cos, n_k)
    lit = 0.0
    shown = np.zeros(n_v)
    s = 0
    for k in range(n_k):
        e = s
        while e < index.size and face_material[face[index[e]]] == k:
            e += 1
        # the material's views taken once: a view made per pixel costs reference counting in the loop
        t0, t1 = offsets[k], offsets[k + 1]
        pk, xk, nk = packed[t0:t1], exclusive[t0:t1], neighbours[t0:t1]
        sk, tk = start[start_off[k] : start_off[k + 1]], tetra[tetra_off[k] : tetra_off[k + 1]]
        index_k = (pk, xk, P_bin[k], origin[k], lo[k], fine_scale[k], fine_to_bin[k], shape[k], sk, tk)
        a0, a1, a2 = ambient[k, 0], ambient[k, 1], ambient[k, 2]
        prev = np.full(n_v, -1)
        for i in index[s:e]:
            d, c = distance[i], cos[i]
            area = d * d / (q[2, i] ** 3 * K[0] * K[1] * max(c, cos_floor))  # score.pixel_areas
            lit += area
            c_up = normal[i, 0] * up[0] + normal[i, 1] * up[1] + normal[i, 2] * up[2]
            for v in range(n_v):
                if not wanted[v, k]:
                    continue
                y0, y1, y2 = transported_target(
                    c_up, c, d, floor_ratio, a0, a1, a2, desired[v, k, 0], desired[v, k, 1], desired[v, k, 2]
                )
                t, _, _, _ = locate(y0, y1, y2, prev[v], index_k, nk, eps, shortcut)
                if t >= 0:
                    prev[v] = t
                    shown[v] += area
        s = e
    return lit, shown
