"""The exact fill of eq. 22–23 at indexed overlap points, with what its misses need next, in one pass.

``split.points.fill`` completes the other projector's given values u_other
at overlap points: the remainder (T' − g_other · LUT_other(u_other)) / g_own
is inverted exactly through ``own``'s LUT (``split.fused._invert_point``,
the rule of ``invert``); where it is outside ``own``'s gamut the nearest
search takes over, with the other's light counted as ambient. The kernel
here reads the points' T', g and XYZ_amb at their indices (no gathered
copies) and, at a miss, writes that ambient and the remainder the nearest
search starts from, so the fill makes one pass over its points.
``fill_indexed_reference`` does the same with ``greedy.fill_in``'s numpy
path (the test holds them to ``TOL.split_float64``).

Small fills (the pair repair's few hundred pixels) run the serial build of
the same kernel: a parallel launch costs more than they do.
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.invert import TetraLUT, invert
from colorstation.invert.interpolate import interpolate
from colorstation.invert.numba_backend import kernel_index
from colorstation.invert.threads import serial_build
from colorstation.invert.tolerances import TOL
from colorstation.split.fused import FILL_BLOCK, _invert_point, _readonly
from colorstation.split.kernels import lut_forward

SERIAL_BELOW = 1 << 13
"""Points below which a fill runs the serial kernel (a parallel launch costs ~0.1–5 ms of CPU on busy cores)."""


def _fill_indexed(
    at,  # (k,) int64 points of the arrays below to fill
    T,  # (m, 3) T' = XYZ_des − XYZ_amb, cd/m² (eq. 19)
    g,  # (m, 2) form factors g_1, g_2
    ambient,  # (m, 3) XYZ_amb, cd/m²
    u_other,  # (k, 3) the other projector's given linear-light values at the points ``at``
    own,  # 0 or 1: the projector whose value is computed
    eps,  # TOL.inside_float64 of the exact inversion
    shortcut,  # TOL.shortcut of the exact inversion
    coords,  # (k, 3) out: own's values, NaN where the remainder is outside its gamut
    found,  # (k,) bool out
    ambient_miss,  # (k, 3) out where not found: XYZ_amb plus the other's light, cd/m²
    remainder_miss,  # (k, 3) out where not found: the remainder in own's LUT space
    o0, o1, o2, XYZ_o,  # the other projector's LUT of the material: node axes and grid (N_r, N_g, N_b, 3)
    p0, e0, P0, s0, l0, f0, m0, n0, st0, t0, bd0,  # own's inversion index (numba_backend.kernel_index)
):  # fmt: skip
    """eq. 22–23 at the points ``at``: the other's light, the remainder, its exact inversion; the misses' inputs."""
    other = 1 - own
    for q in numba.prange(at.shape[0]):
        inv = (p0, e0, P0, s0, l0, f0, m0, n0, st0, t0, bd0)
        p = at[q]
        F = interpolate(o0, o1, o2, XYZ_o, u_other[q, 0], u_other[q, 1], u_other[q, 2])
        y0 = (T[p, 0] - g[p, other] * F[0]) / g[p, own]
        y1 = (T[p, 1] - g[p, other] * F[1]) / g[p, own]
        y2 = (T[p, 2] - g[p, other] * F[2]) / g[p, own]
        ok, c0, c1, c2 = _invert_point(inv, eps, shortcut, y0, y1, y2)
        found[q] = ok
        if ok:
            coords[q, 0], coords[q, 1], coords[q, 2] = c0, c1, c2
        else:
            coords[q, 0] = coords[q, 1] = coords[q, 2] = np.nan
            for c in range(3):
                a = ambient[p, c] + g[p, other] * F[c]
                ambient_miss[q, c] = a
                remainder_miss[q, c] = (T[p, c] + ambient[p, c] - a) / g[p, own]


fill_indexed_kernel = numba.njit(cache=True, parallel=True, error_model="numpy")(_fill_indexed)
fill_indexed_serial = serial_build(_fill_indexed, error_model="numpy")


def fill_indexed(tetra: tuple[TetraLUT, TetraLUT], at, T, g, ambient, u_other, own: int, check=None):
    """Projector ``own``'s exact fill at the points ``at`` (k,) of T, g, ambient (m, …), ``u_other`` (k, 3).

    Returns coords (k, 3) (NaN where not found), found (k,) bool and, where
    not found, the ambient with the other's light and the remainder (k, 3)
    each (undefined elsewhere). In blocks of ``fused.FILL_BLOCK`` points,
    ``check`` called before each (a caller's way to stop by raising).
    """
    k = len(at)
    coords, found = np.empty((k, 3)), np.zeros(k, dtype=bool)
    ambient_miss, remainder_miss = np.empty((k, 3)), np.empty((k, 3))
    at = np.ascontiguousarray(at, dtype=np.int64)
    u_other = np.ascontiguousarray(u_other, dtype=np.float64)
    arrays = [_readonly(a) for a in (*tetra[1 - own].nodes, tetra[1 - own].XYZ)]
    arrays += [_readonly(a) for a in kernel_index(tetra[own])]
    kernel = fill_indexed_serial if k < SERIAL_BELOW else fill_indexed_kernel
    for start in range(0, k, FILL_BLOCK):
        if check is not None:
            check()
        b = slice(start, start + FILL_BLOCK)
        kernel(
            at[b],
            T,
            g,
            ambient,
            u_other[b],
            own,
            TOL.inside_float64,
            TOL.shortcut,
            coords[b],
            found[b],
            ambient_miss[b],
            remainder_miss[b],
            *arrays,
        )
    return coords, found, ambient_miss, remainder_miss


def fill_indexed_reference(tetra: tuple[TetraLUT, TetraLUT], at, T, g, ambient, u_other, own: int, check=None):
    """numpy reference of :func:`fill_indexed` (``greedy.fill_in``'s vectorised path): the same arguments and result."""
    other = 1 - own
    T, g, ambient = T[at], g[at], ambient[at]
    light = g[:, other, None] * lut_forward(tetra[other], u_other)
    coords, found = invert(tetra[own], (T - light) / g[:, own, None], backend="numpy")
    ambient_miss = ambient + light
    return coords, found, ambient_miss, (T + ambient - ambient_miss) / g[:, own, None]
