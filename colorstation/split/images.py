"""One projector's split values written into its images, in one numba pass per block of pixels.

``split_images`` replaces, at the pixels of the overlap and of the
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

from dataclasses import dataclass, field, fields

import numba
import numpy as np

from colorstation.invert.threads import serial_build
from colorstation.lut.linearize import table_value, uniform_table_lookup
from colorstation.solve.frame import MASK_FALLBACK, ProjectorFrame
from colorstation.split.points import SOLVED_DELTA_E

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


@dataclass
class SplitFrame(ProjectorFrame):
    """A :class:`ProjectorFrame` with the counts of its overlap with the other projector.

    overlap : dict written under ``"overlap"`` by :meth:`stats` — partner,
        role (lead or follow), method, pixels (overlap pixels of this image),
        solved (mask class 3), greedy_solved and search_solved (what each
        method solves), alone (reproducible by this projector alone), gained
        (solved but not alone: thanks to the second projector) and the
        solved and gained fractions of the pixels.
    """

    overlap: dict = field(default_factory=dict)

    def stats(self) -> dict:
        stats = super().stats()
        stats["overlap"] = dict(self.overlap)
        return stats


def split_images(luts, own: int, solo: ProjectorFrame, geometry, parts, u, check=None) -> SplitFrame:
    """``solo`` with the pixels of ``parts`` replaced by projector ``own``'s values ``u[own]``, in place.

    ``parts``: (OverlapPoints, Predicted, solved_class) for disjoint sets of
    pixels (the overlap, class 3 when solved; the border band, which has no
    split, class 1); a pixel not solved gets class 2.

    Each Predicted holds the Lab and ΔE* predicted at the points from this
    pixel's value and the other projector's actual value at the partner
    pixel, so ``delta_E`` shows what the nearest-pixel registration leaves,
    also where the pixel is solved (mask class 3). ``solo``'s images are
    written, not copied: the split's own solo solve, not used after this.
    """
    rgb = solo.rgb.reshape(-1, 3)
    mask = solo.mask.reshape(-1)
    de = solo.delta_E.reshape(-1)
    lab = solo.achieved_Lab.reshape(-1, 3)
    table = luts[own].curves.uniform_inverse
    for P, predicted, solved_class in parts:
        classes = (solved_class, MASK_FALLBACK)
        write_images(
            P.rows,
            geometry.index,
            u[own],
            table,
            predicted.dE,
            predicted.Lab,
            classes,
            SOLVED_DELTA_E,
            (rgb, mask, de, lab),
            check,
        )
    h, w = solo.mask.shape
    values = {f.name: getattr(solo, f.name) for f in fields(ProjectorFrame)}
    values.update(
        rgb=rgb.reshape(h, w, 3),
        mask=mask.reshape(h, w),
        delta_E=de.reshape(h, w),
        achieved_Lab=lab.reshape(h, w, 3),
        timings_ms=dict(solo.timings_ms),
    )
    return SplitFrame(**values)
