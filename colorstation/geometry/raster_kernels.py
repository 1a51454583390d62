"""Numba kernels of the raster caster (colorstation.geometry.raster).

Device frame throughout (x right, y down, z forward, lens centre at 0), so a
pixel's ray is ``s · q`` with ``q = (x, y, 1)`` its undistorted normalised
coordinate and ``s > 0`` the device depth. A triangle (a, b, c) is hit iff
``q`` lies in the cone spanned by a, b, c, i.e. iff the three oriented edge
functions ``E_a = σ q·(b×c)``, ``E_b = σ q·(c×a)``, ``E_c = σ q·(a×b)``
(σ = sign det(a, b, c)) are all ≥ 0; then ``(E_a, E_b, E_c) / ΣE`` are the
barycentrics of the hit and ``s = |det| / ΣE``. This holds for any vertex
depths, also behind the lens. A shared edge gives exactly opposite edge
functions on its two triangles (the cross product is exactly antisymmetric in
floating point and no FMA contraction is allowed here), so the inclusive test
leaves no cracks.

Kernels, in call order per frame: :func:`device_vertices`,
:func:`setup_triangles` (edge functions and pixel range per face, parallel
over chunks of faces), :func:`band_lists` (CSR lists of the faces meeting
each band of rows), :func:`raster_bands` (z-buffer and hit attributes,
parallel over bands: a band owns its rows, no atomics).
"""

from __future__ import annotations

import numba as nb
import numpy as np

SETUP_CHUNK = 4096
"""Faces per parallel work unit of :func:`setup_triangles` (one scratch polygon each)."""
MAX_POLYGON = 8
"""Clipping the image box (4 corners) by the 3 edge half-planes adds at most one corner each."""


@nb.njit(cache=True, parallel=True)
def device_vertices(vertices, R, C, out):
    """out (V, 3) = (vertices (V, 3) − C (3,)) · R (3, 3): world to device frame."""
    for i in nb.prange(vertices.shape[0]):
        x, y, z = vertices[i, 0] - C[0], vertices[i, 1] - C[1], vertices[i, 2] - C[2]
        for j in range(3):
            out[i, j] = x * R[0, j] + y * R[1, j] + z * R[2, j]


@nb.njit(cache=True, inline="always")
def _distort(k1, k2, p1, p2, k3, x, y):
    """OpenCV distortion of one normalised point (camera.distort_normalized)."""
    r2 = x * x + y * y
    c = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    return (x * c + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x), y * c + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y)


@nb.njit(cache=True)
def curvature_bound(k1, k2, p1, p2, k3, X, Y):
    """Bounds (h_x, h_y) on the second directional derivatives of the distortion.

    For every unit direction w and every point with |x| ≤ X, |y| ≤ Y:
    ``|wᵀ H_x w| ≤ h_x`` and ``|wᵀ H_y w| ≤ h_y``, where H_x, H_y are the
    Hessians of x_d(x, y) and y_d(x, y). Each Hessian entry is bounded term by
    term (|x| ≤ X, |y| ≤ Y, r² ≤ X² + Y²) and ‖H‖₂ ≤ ‖H‖_F.
    With x_d = x c(r²) + 2 p1 x y + p2 (r² + 2x²), c' = k1 + 2 k2 r² + 3 k3 r⁴,
    c'' = 2 k2 + 6 k3 r²:  ∂²x_d/∂x² = 6x c' + 4x³ c'' + 6 p2,
    ∂²x_d/∂x∂y = 2y c' + 4x²y c'' + 2 p1, ∂²x_d/∂y² = 2x c' + 4xy² c'' + 2 p2,
    and y_d likewise with x ↔ y, p1 ↔ p2.
    """
    k1, k2, p1, p2, k3 = abs(k1), abs(k2), abs(p1), abs(p2), abs(k3)
    S = X * X + Y * Y
    c1 = k1 + 2.0 * k2 * S + 3.0 * k3 * S * S
    c2 = 2.0 * k2 + 6.0 * k3 * S
    xx = 6.0 * X * c1 + 4.0 * X**3 * c2 + 6.0 * p2
    xy = 2.0 * Y * c1 + 4.0 * X * X * Y * c2 + 2.0 * p1
    yy = 2.0 * X * c1 + 4.0 * X * Y * Y * c2 + 2.0 * p2
    h_x = np.sqrt(xx * xx + 2.0 * xy * xy + yy * yy)
    xx = 2.0 * Y * c1 + 4.0 * X * X * Y * c2 + 2.0 * p1
    xy = 2.0 * X * c1 + 4.0 * X * Y * Y * c2 + 2.0 * p2
    yy = 6.0 * Y * c1 + 4.0 * Y**3 * c2 + 6.0 * p1
    h_y = np.sqrt(xx * xx + 2.0 * xy * xy + yy * yy)
    return h_x, h_y


@nb.njit(cache=True, inline="always")
def _clip(px, py, m, A, B, Cc, qx, qy):
    """Clip the convex polygon px, py (m corners) to A x + B y + Cc ≥ 0 into qx, qy; new count."""
    k = 0
    for i in range(m):
        j = i + 1 if i + 1 < m else 0
        fi = A * px[i] + B * py[i] + Cc
        fj = A * px[j] + B * py[j] + Cc
        if fi >= 0.0:
            qx[k], qy[k] = px[i], py[i]
            k += 1
        if (fi >= 0.0) != (fj >= 0.0):
            t = fi / (fi - fj)
            qx[k], qy[k] = px[i] + t * (px[j] - px[i]), py[i] + t * (py[j] - py[i])
            k += 1
    return k


@nb.njit(cache=True, parallel=True)
def setup_triangles(P, faces, castable, dist, K, box, width, height, guard, edges, absdet, ranges):
    """Edge functions and pixel range of every face.

    Parameters
    ----------
    P : (V, 3) float64 device-frame vertices
    faces : (F, 3) int64; castable : (F,) bool (False: degenerate, never hit)
    dist : (5,) k1 k2 p1 p2 k3; K : (4,) fx fy cx cy; box : (4,) x_min x_max y_min y_max,
        the bounds of every pixel's undistorted normalised coordinate
    width, height : image size; guard : float, px added on every side of a range
    edges : (F, 9) out, σ(b×c), σ(c×a), σ(a×b); absdet : (F,) out, |det(a, b, c)|
    ranges : (F, 4) int64 out, u0 u1 v0 v1 inclusive pixel range (empty: v0 > v1)

    The footprint polygon is the projected triangle when all vertices are in
    front of the lens and project inside ``box``; otherwise ``box`` clipped by
    the three edge half-planes on z = 1 (exact for vertices behind the lens).
    Its distorted corners' bounding box, widened by 0.5·h·d² (h from
    :func:`curvature_bound` over the polygon's |x|, |y|; d² its bounding-box
    diagonal squared: the linear-interpolation error of the distortion over a
    convex polygon) plus ``guard``, holds every pixel whose ray can hit.
    """
    n = faces.shape[0]
    for chunk in nb.prange((n + SETUP_CHUNK - 1) // SETUP_CHUNK):
        f0, f1 = chunk * SETUP_CHUNK, min(n, (chunk + 1) * SETUP_CHUNK)
        setup_faces(f0, f1, P, faces, castable, dist, K, box, width, height, guard, edges, absdet, ranges)


@nb.njit(cache=True)
def setup_faces(f0, f1, P, faces, castable, dist, K, box, width, height, guard, edges, absdet, ranges):
    """Faces f0 … f1 − 1 of :func:`setup_triangles` (same arguments), serially with one scratch polygon."""
    distorted = dist[0] != 0.0 or dist[1] != 0.0 or dist[2] != 0.0 or dist[3] != 0.0 or dist[4] != 0.0
    px = np.empty(MAX_POLYGON)
    py = np.empty(MAX_POLYGON)
    qx = np.empty(MAX_POLYGON)
    qy = np.empty(MAX_POLYGON)
    for f in range(f0, f1):
        ranges[f, 0], ranges[f, 1], ranges[f, 2], ranges[f, 3] = 0, -1, 0, -1
        absdet[f] = 0.0
        if not castable[f]:
            continue
        ia, ib, ic = faces[f, 0], faces[f, 1], faces[f, 2]
        ax, ay, az = P[ia, 0], P[ia, 1], P[ia, 2]
        bx, by, bz = P[ib, 0], P[ib, 1], P[ib, 2]
        cx_, cy_, cz = P[ic, 0], P[ic, 1], P[ic, 2]
        inside = False
        if az > 0.0 and bz > 0.0 and cz > 0.0:
            px[0], py[0] = ax / az, ay / az
            px[1], py[1] = bx / bz, by / bz
            px[2], py[2] = cx_ / cz, cy_ / cz
            x0, x1 = min(px[0], px[1], px[2]), max(px[0], px[1], px[2])
            y0, y1 = min(py[0], py[1], py[2]), max(py[0], py[1], py[2])
            if x1 < box[0] or x0 > box[1] or y1 < box[2] or y0 > box[3]:
                continue
            inside = x0 >= box[0] and x1 <= box[1] and y0 >= box[2] and y1 <= box[3]
        if inside:
            # the projected triangle is the footprint: a range holding no pixel centre (most faces of a
            # dense mesh in a preview) needs no edge functions
            u0, u1, v0, v1 = _pixel_range(px, py, 3, distorted, dist, K, width, height, guard)
            if not (u0 <= u1 and v0 <= v1):
                continue
        n0 = (by * cz - bz * cy_, bz * cx_ - bx * cz, bx * cy_ - by * cx_)  # b × c
        n1 = (cy_ * az - cz * ay, cz * ax - cx_ * az, cx_ * ay - cy_ * ax)  # c × a
        n2 = (ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)  # a × b
        det = ax * n0[0] + ay * n0[1] + az * n0[2]
        if det == 0.0:  # plane through the lens: seen edge-on
            continue
        sg = 1.0 if det > 0.0 else -1.0
        for j in range(3):
            edges[f, j], edges[f, 3 + j], edges[f, 6 + j] = sg * n0[j], sg * n1[j], sg * n2[j]
        absdet[f] = abs(det)
        if not inside:
            px[0], py[0], px[1], py[1] = box[0], box[2], box[1], box[2]
            px[2], py[2], px[3], py[3] = box[1], box[3], box[0], box[3]
            m = 4
            for j in range(3):
                m = _clip(px, py, m, edges[f, 3 * j], edges[f, 3 * j + 1], edges[f, 3 * j + 2], qx, qy)
                for k in range(m):
                    px[k], py[k] = qx[k], qy[k]
            if m == 0:
                continue
            u0, u1, v0, v1 = _pixel_range(px, py, m, distorted, dist, K, width, height, guard)
        if u0 <= u1 and v0 <= v1:
            ranges[f, 0], ranges[f, 1], ranges[f, 2], ranges[f, 3] = int(u0), int(u1), int(v0), int(v1)


@nb.njit(cache=True, inline="always")
def _pixel_range(px, py, m, distorted, dist, K, width, height, guard):
    """u0, u1, v0, v1 (floats, inclusive; empty when u0 > u1 or v0 > v1) of footprint polygon px, py (m corners)."""
    k1, k2, p1, p2, k3 = dist[0], dist[1], dist[2], dist[3], dist[4]
    x0 = x1 = px[0]
    y0 = y1 = py[0]
    for k in range(1, m):
        x0, x1, y0, y1 = min(x0, px[k]), max(x1, px[k]), min(y0, py[k]), max(y1, py[k])
    mx = my = 0.0
    if distorted:
        hx, hy = curvature_bound(k1, k2, p1, p2, k3, max(-x0, x1), max(-y0, y1))
        d2 = (x1 - x0) ** 2 + (y1 - y0) ** 2
        mx, my = 0.5 * hx * d2, 0.5 * hy * d2
        x0, y0 = _distort(k1, k2, p1, p2, k3, px[0], py[0])
        x1, y1 = x0, y0
        for k in range(1, m):
            xd, yd = _distort(k1, k2, p1, p2, k3, px[k], py[k])
            x0, x1, y0, y1 = min(x0, xd), max(x1, xd), min(y0, yd), max(y1, yd)
    u0 = max(np.ceil(K[0] * (x0 - mx) + K[2] - guard), 0.0)
    u1 = min(np.floor(K[0] * (x1 + mx) + K[2] + guard), width - 1.0)
    v0 = max(np.ceil(K[1] * (y0 - my) + K[3] - guard), 0.0)
    v1 = min(np.floor(K[1] * (y1 + my) + K[3] + guard), height - 1.0)
    return u0, u1, v0, v1


@nb.njit(cache=True)
def band_lists(ranges, band_rows, n_bands):
    """Faces meeting each band of ``band_rows`` rows, in increasing face order (CSR).

    Returns start (n_bands + 1,) int64 and items (start[-1],) int64: band b's
    faces are items[start[b]:start[b + 1]].
    """
    count = np.zeros(n_bands + 1, np.int64)
    for f in range(ranges.shape[0]):
        if ranges[f, 2] <= ranges[f, 3]:
            for b in range(ranges[f, 2] // band_rows, ranges[f, 3] // band_rows + 1):
                count[b + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    items = np.empty(start[-1], np.int64)
    for f in range(ranges.shape[0]):
        if ranges[f, 2] <= ranges[f, 3]:
            for b in range(ranges[f, 2] // band_rows, ranges[f, 3] // band_rows + 1):
                items[fill[b]] = f
                fill[b] += 1
    return start, items


@nb.njit(cache=True, parallel=True)
def raster_bands(
    start,
    items,
    ranges,
    edges,
    absdet,
    q,
    width,
    height,
    band_rows,
    R,
    C,
    normals,
    has_vn,
    face,
    distance,
    point,
    normal,
    cos_incidence,
):
    """First hits of every pixel, in the Hits convention, band by band in parallel.

    Per band: a z-buffer over its faces by ray distance t = s·|q| (on equal
    distance the lower face index wins); a face that wins a pixel writes its
    hit attributes at once, while its data is in registers (a later, nearer
    face overwrites them). Pixels no face won get face −1, distance inf, NaN.

    Parameters
    ----------
    start, items : band lists (:func:`band_lists`); ranges, edges, absdet :
        from :func:`setup_triangles`
    q : (3, H·W) float64 x, y of the undistorted normalised pixel coordinates
        and |q| = √(x² + y² + 1), row-major
    R : (3, 3), C : (3,) the world-from-device pose
    normals : (F, 12) face normal, then the vertex normals of the face's
        corners 0, 1, 2 (used when has_vn). Barycentrics u = E_b/ΣE,
        v = E_c/ΣE weigh corners 1 and 2 as Embree's do.
    face (n,) int64, distance (n,), point (n, 3), normal (n, 3),
        cos_incidence (n,) : out

    Bands differ in work (the object fills part of the frame): call it under
    ``numba.parallel_chunksize(1)`` so that threads take them one by one.
    """
    hits = (face, distance, point, normal, cos_incidence)
    for b in nb.prange(start.size - 1):
        r0 = b * band_rows
        r1 = min(height, r0 + band_rows)
        rows = items[start[b] : start[b + 1]]
        raster_rows(rows, ranges, edges, absdet, q, width, r0, r1, R, C, normals, has_vn, hits)


@nb.njit(cache=True)
def raster_rows(faces, ranges, edges, absdet, q, width, r0, r1, R, C, normals, has_vn, hits):
    """Rows r0 … r1 − 1 of :func:`raster_bands`, over ``faces`` (those meeting them); ``hits`` is the
    tuple of its five out arrays (face, distance, point, normal, cos_incidence)."""
    face, distance, point, normal, cos_incidence = hits
    for i in range(r0 * width, r1 * width):
        face[i] = -1
        distance[i] = np.inf
    for f in faces:
        e0x, e0y, e0z = edges[f, 0], edges[f, 1], edges[f, 2]
        e1x, e1y, e1z = edges[f, 3], edges[f, 4], edges[f, 5]
        e2x, e2y, e2z = edges[f, 6], edges[f, 7], edges[f, 8]
        ad = absdet[f]
        gx, gy, gz = normals[f, 0], normals[f, 1], normals[f, 2]
        for v in range(max(ranges[f, 2], r0), min(ranges[f, 3], r1 - 1) + 1):
            for i in range(v * width + ranges[f, 0], v * width + ranges[f, 1] + 1):
                x, y = q[0, i], q[1, i]
                E0 = e0x * x + e0y * y + e0z
                E1 = e1x * x + e1y * y + e1z
                E2 = e2x * x + e2y * y + e2z
                if not (E0 >= 0.0 and E1 >= 0.0 and E2 >= 0.0 and E0 + E1 + E2 > 0.0):
                    continue
                inv_total = 1.0 / (E0 + E1 + E2)
                t = ad * inv_total * q[2, i]
                if t >= distance[i]:
                    continue
                distance[i] = t
                face[i] = f
                # shading written out here: a helper taking arrays would cost
                # reference counting on every hit
                inv_length = 1.0 / q[2, i]
                dx = (R[0, 0] * x + R[0, 1] * y + R[0, 2]) * inv_length  # R q/|q|
                dy = (R[1, 0] * x + R[1, 1] * y + R[1, 2]) * inv_length
                dz = (R[2, 0] * x + R[2, 1] * y + R[2, 2]) * inv_length
                point[i, 0] = C[0] + t * dx
                point[i, 1] = C[1] + t * dy
                point[i, 2] = C[2] + t * dz
                nx, ny, nz = gx, gy, gz
                if has_vn:
                    bu, bv = E1 * inv_total, E2 * inv_total
                    bw = 1.0 - bu - bv
                    sx = bw * normals[f, 3] + bu * normals[f, 6] + bv * normals[f, 9]
                    sy = bw * normals[f, 4] + bu * normals[f, 7] + bv * normals[f, 10]
                    sz = bw * normals[f, 5] + bu * normals[f, 8] + bv * normals[f, 11]
                    # on the face normal's side; the face normal where it cancels
                    # out (the 1e-9 of raycast._Caster._fill)
                    if sx * gx + sy * gy + sz * gz < 0.0:
                        sx, sy, sz = -sx, -sy, -sz
                    norm = np.sqrt(sx * sx + sy * sy + sz * sz)
                    if norm > 1e-9:
                        inv_norm = 1.0 / norm
                        nx, ny, nz = sx * inv_norm, sy * inv_norm, sz * inv_norm
                if dx * gx + dy * gy + dz * gz > 0.0:  # turn to the ray's side
                    nx, ny, nz = -nx, -ny, -nz
                normal[i, 0] = nx
                normal[i, 1] = ny
                normal[i, 2] = nz
                cos_incidence[i] = min(max(-(dx * nx + dy * ny + dz * nz), 0.0), 1.0)
    for i in range(r0 * width, r1 * width):
        if face[i] < 0:
            point[i, 0] = point[i, 1] = point[i, 2] = np.nan
            normal[i, 0] = normal[i, 1] = normal[i, 2] = np.nan
            cos_incidence[i] = np.nan
