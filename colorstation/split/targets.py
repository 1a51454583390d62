"""The split's inputs at overlap points in one numba pass: both form factors, XYZ_amb, T′ and the desired CIELAB.

``split.points.overlap_points`` needs, at every hit q of projector ``own``
that the other projector also lights (its rows ``rows``):

    g_own   = cos θ_q / (π d_q²)                       (eq. 17, the hit's own)
    g_other = cos θ_b / (π |Q − c_b|²) at Q itself     (eq. 17, toward the other lens c_b)
    XYZ_amb = E(n_q)/E_up · ambient_k,   E(n)/E_up = (1 + n·up)/2 + floor_ratio (1 − n·up)/2
    T′      = XYZ_des,k − XYZ_amb                      (eq. 19)

with the material k's desired XYZ and its CIELAB. :func:`targets_kernel`
does that per point in one parallel pass (the numpy path gathered the hits'
points and normals, took a norm, an einsum, a matrix product and a slice
assignment per material: ~0.4 s at full resolution on two busy cores);
:func:`targets_reference` is that numpy path, and the test holds the kernel
to it (``TOL.split_float64``, relative). The kernel sums the dot product
toward the other lens in the order numpy's einsum sums three products
((0 + 2) + 1) and everything else in the order of the numpy expressions, so
on the demo pair both give the same values to the bit.

Both take the same arguments: rows (m,) int64; the own projector's
distance, cos_incidence (n,), point, normal (n, 3) and material (n,) of
its PixelGeometry; position (3,) the other's lens centre; up (3,) and
floor_ratio, the scene's ambient model; wanted (K,) bool, the materials
with a desired colour (points of the others keep zeros); ambient_k,
XYZ_des, Lab_k (K, 3) per material; own (0 or 1, the column of g that is
the own projector's); and the outputs g (m, 2), ambient, T, Lab_des (m, 3).
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.invert.threads import serial_build
from colorstation.lut.transport import form_factor
from colorstation.scene.model import ambient_weight

BLOCK = 1 << 18
"""Points whose inputs are set between two cancellation checks (~2 ms of CPU on two quiet cores)."""
SERIAL_BELOW = 1 << 13
"""Points below which the serial build runs (the border band's few: a parallel launch costs more)."""


def _targets(
    rows,  # (m,) int64 the own projector's hits that have a partner
    distance,  # (n,) d_q of the own hits, scene units
    cos_incidence,  # (n,) −r_qᵀ n_q of the own hits
    point,  # (n, 3) the own hits, world, scene units
    normal,  # (n, 3) their unit normals
    material,  # (n,) int64 material of each own hit
    position,  # (3,) the other projector's lens centre, scene units
    up,  # (3,) the ambient model's up direction (unit)
    floor_ratio,  # the ambient model's floor ratio
    wanted,  # (K,) bool: material k has a desired colour
    ambient_k,  # (K, 3) XYZ_amb of material k under E_up, cd/m²
    XYZ_des,  # (K, 3) desired XYZ of material k, cd/m²
    Lab_k,  # (K, 3) its CIELAB
    own,  # 0 or 1: the column of g that is the own projector's
    g,  # (m, 2) out: form factors (leader, follower)
    ambient,  # (m, 3) out: XYZ_amb, cd/m²
    T,  # (m, 3) out: T′ = XYZ_des − XYZ_amb (eq. 19), cd/m²
    Lab_des,  # (m, 3) out: desired CIELAB
):  # fmt: skip
    """Both form factors (eq. 17), XYZ_amb, T′ (eq. 19) and Lab_des at the own hits ``rows``."""
    other = 1 - own
    for j in numba.prange(rows.shape[0]):
        q = rows[j]
        d = distance[q]
        g[j, own] = cos_incidence[q] / (np.pi * (d * d))
        t0 = position[0] - point[q, 0]
        t1 = position[1] - point[q, 1]
        t2 = position[2] - point[q, 2]
        d_b = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        cos_b = ((t0 * normal[q, 0] + t2 * normal[q, 2]) + t1 * normal[q, 1]) / d_b  # einsum's order
        g[j, other] = cos_b / (np.pi * (d_b * d_b))
        k = material[q]
        if not wanted[k]:
            for c in range(3):
                ambient[j, c] = T[j, c] = Lab_des[j, c] = 0.0
            continue
        c_up = normal[q, 0] * up[0] + normal[q, 1] * up[1] + normal[q, 2] * up[2]
        w = (1 + c_up) / 2 + floor_ratio * (1 - c_up) / 2
        for c in range(3):
            a = w * ambient_k[k, c]
            ambient[j, c] = a
            T[j, c] = XYZ_des[k, c] - a
            Lab_des[j, c] = Lab_k[k, c]


targets_kernel = numba.njit(cache=True, parallel=True, error_model="numpy")(_targets)
targets_serial = serial_build(_targets, error_model="numpy")


def targets(rows, geometry, position, ambient_model, wanted, ambient_k, XYZ_des, Lab_k, own: int, check=None):
    """g (m, 2), XYZ_amb, T′ and Lab_des (m, 3) at the hits ``rows`` (m,) of ``geometry`` (the own projector's).

    ``position`` (3,) the other projector's lens centre; ``ambient_model`` the scene's AmbientSpec;
    ``wanted`` (K,), ``ambient_k``, ``XYZ_des``, ``Lab_k`` (K, 3) per material (module docstring).
    In blocks of :data:`BLOCK` points, ``check`` called before each (a caller's way to stop by raising).
    """
    m = rows.size
    g, ambient, T, Lab_des = np.empty((m, 2)), np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
    hits = [np.ascontiguousarray(a) for a in (geometry.distance, geometry.cos_incidence, geometry.point)]
    hits += [np.ascontiguousarray(geometry.normal), np.ascontiguousarray(geometry.material, dtype=np.int64)]
    model = (np.asarray(position, dtype=np.float64), np.asarray(ambient_model.up, dtype=np.float64))
    kernel = targets_serial if m < SERIAL_BELOW else targets_kernel
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    for start in range(0, m, BLOCK):
        if check is not None:
            check()
        b = slice(start, start + BLOCK)
        kernel(
            rows[b],
            *hits,
            *model,
            float(ambient_model.floor_ratio),
            wanted,
            ambient_k,
            XYZ_des,
            Lab_k,
            own,
            g[b],
            ambient[b],
            T[b],
            Lab_des[b],
        )
    return g, ambient, T, Lab_des


def targets_reference(
    rows,
    distance,
    cos_incidence,
    point,
    normal,
    material,
    position,
    up,
    floor_ratio,
    wanted,
    ambient_k,
    XYZ_des,
    Lab_k,
    own,
    g,
    ambient,
    T,
    Lab_des,
):
    """numpy reference of :func:`targets_kernel` (colorstation.lut.transport and the scene's ambient model)."""
    to_b = position - point[rows]
    d_b = np.linalg.norm(to_b, axis=1)
    g[:, own] = form_factor(distance[rows], cos_incidence[rows])
    g[:, 1 - own] = form_factor(d_b, np.einsum("ij,ij->i", to_b, normal[rows]) / d_b)
    k = material[rows]
    on = wanted[k]
    ambient[:], T[:], Lab_des[:] = 0.0, 0.0, 0.0
    ambient[on] = ambient_weight(normal[rows[on]], up, floor_ratio)[:, None] * ambient_k[k[on]]
    T[on] = XYZ_des[k[on]] - ambient[on]
    Lab_des[on] = Lab_k[k[on]]
