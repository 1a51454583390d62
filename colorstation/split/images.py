"""One projector's split values written into its images, in one numba pass per block of pixels.

``split.overlap._frame`` replaces, at the pixels of the overlap and of the
border band, the solo solve's images by the split's: the drive value of
the pixel's linear-light value u (d_c = f_c⁻¹(u_c), the 1D step after
eq. 9: ``colorstation.lut.linearize``) clipped to 0…1, the mask class
(solved or not, by the predicted ΔE*), the predicted ΔE* and CIELAB.
:func:`images_kernel` does the gather of u, the table look-up, the clip
and the four scatters per pixel (the numpy path, :func:`images_reference`,
made ~12 passes and copies over the pixels); the test holds them equal.

Both take the same arguments: rows (m,) int64, the points' rows of the
projector's PixelGeometry; index (n,) int64, each row's flat pixel; u (n, 3)
linear light of every row; table (3, S), f⁻¹ sampled uniformly on
u ∈ [0, 1] (``ToneCurves.uniform_inverse``); dE (m,) and Lab (m, 3)
predicted at the points; solved_class and unsolved_class the mask classes
for dE ≤ ``solved_below`` and otherwise (NaN is not solved); and the flat
images rgb (H·W, 3) float32, mask (H·W,) uint8, delta_E (H·W,) float32,
achieved_Lab (H·W, 3) float32, written at the points' pixels.
"""

from __future__ import annotations

import numba
import numpy as np

from colorstation.invert.threads import serial_build
from colorstation.lut.linearize import table_value, uniform_table_lookup

BLOCK = 1 << 18
"""Pixels written between two cancellation checks (~3 ms of CPU on two quiet cores)."""
SERIAL_BELOW = 1 << 13
"""Pixels below which the serial build runs (the border band's few: a parallel launch costs more)."""


def _images(
    rows,  # (m,) int64 the points' rows of the projector's PixelGeometry
    index,  # (n,) int64 flat pixel of each row
    u,  # (n, 3) linear-light value of every row
    table,  # (3, S) f⁻¹ sampled uniformly on u ∈ [0, 1]
    dE,  # (m,) predicted ΔE* at the points
    Lab,  # (m, 3) predicted CIELAB at the points
    solved_class,  # mask class where dE ≤ solved_below
    unsolved_class,  # mask class elsewhere (NaN included)
    solved_below,  # SOLVED_DELTA_E
    rgb,  # (H·W, 3) float32 out at the points' pixels: drive values 0…1
    mask,  # (H·W,) uint8 out: the class
    delta_E,  # (H·W,) float32 out: dE
    achieved_Lab,  # (H·W, 3) float32 out: Lab
):  # fmt: skip
    """The drive value, class, ΔE* and CIELAB of each point written at its pixel."""
    scale = (table.shape[1] - 1) / 1.0
    for j in numba.prange(rows.shape[0]):
        r = rows[j]
        p = index[r]
        for c in range(3):
            d = table_value(table, c, u[r, c], 0.0, scale)
            if d < 0.0:
                d = 0.0
            elif d > 1.0:
                d = 1.0
            rgb[p, c] = d
            achieved_Lab[p, c] = Lab[j, c]
        delta_E[p] = dE[j]
        mask[p] = solved_class if dE[j] <= solved_below else unsolved_class


images_kernel = numba.njit(cache=True, parallel=True)(_images)
images_serial = serial_build(_images)


def images_reference(
    rows, index, u, table, dE, Lab, solved_class, unsolved_class, solved_below, rgb, mask, delta_E, achieved_Lab
):
    """numpy reference of :func:`images_kernel`: the same arguments and result."""
    pixels = index[rows]
    rgb[pixels] = np.clip(uniform_table_lookup(np.ascontiguousarray(u[rows]), table, 0.0, 1.0), 0.0, 1.0)
    mask[pixels] = np.where(dE <= solved_below, solved_class, unsolved_class)
    delta_E[pixels] = dE
    achieved_Lab[pixels] = Lab


def write_images(rows, index, u, table, dE, Lab, classes, solved_below, images, check=None) -> None:
    """:func:`images_kernel` in blocks of :data:`BLOCK` points, ``check`` called before each (a caller's way
    to stop by raising); ``classes`` (solved, unsolved), ``images`` (rgb, mask, delta_E, achieved_Lab)."""
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    index = np.ascontiguousarray(index, dtype=np.int64)
    kernel = images_serial if rows.size < SERIAL_BELOW else images_kernel
    for start in range(0, rows.size, BLOCK):
        if check is not None:
            check()
        b = slice(start, start + BLOCK)
        kernel(rows[b], index, u, table, dE[b], Lab[b], *classes, solved_below, *images)
