"""Bounds on what a scene may ask for: file sizes read whole, allocations per projector
pixel, and the physical ranges of its values.

Each bound is far beyond any real review set-up and far below what would exhaust the
machine, so a typo (``resolution = [200000, 150000]``: 30 G pixels, ~224 GiB of per-pixel
arrays) or a wrong file (a 2 GB OBJ) is a clear error naming the key instead of a
traceback, a swap storm or an out-of-memory kill. docs/formats.md lists them.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

MiB = 1024 * 1024

#: Largest side of a projector image, pixels (16K; 8K projectors are 8192 wide).
MAX_SIDE = 16384
#: Most pixels of a projector image: 8K UHD (8192 × 4320 = 35 M) fits; the solver keeps
#: a few dozen bytes per pixel (drive, Lab, masks, hits), so 64 M pixels is a few GiB.
MAX_PIXELS = 64 * 1024 * 1024
#: Largest mesh file read, bytes: a car mock-up's scan is tens to hundreds of MiB as OBJ.
MAX_MESH_BYTES = 1024 * MiB
#: Largest LUT measurement (.ti3) read, bytes: a 33³ grid with 81 bands and repeats is ~60 MiB.
MAX_LUT_BYTES = 256 * MiB
#: Largest scene TOML, spectrum, pose file read, bytes (each is a few KiB).
MAX_TEXT_BYTES = 16 * MiB
#: Design illuminance, lux: above direct sunlight (~100,000 lx) is no review light.
MAX_ILLUMINANCE = 200_000.0
#: Desired CIELAB: L* within 0…100 (brighter than the reference white is no diffuse paint),
#: |a*|, |b*| within 200 (real colours stay within about ±130).
LAB_L_RANGE = (0.0, 100.0)
MAX_AB = 200.0
#: Principal point: within this many image widths (heights) beyond the image, lens shift included.
MAX_PRINCIPAL_OFFSET = 2.0
#: Focal length in pixels: between 0.05 and 100 image widths (ultra-short throw to long lens).
FOCAL_RANGE = (0.05, 100.0)
#: Tracking body ids: DTrack's are small 0-based indices.
MAX_BODY_ID = 2**31 - 1

#: ``error(key, message, expected)`` → the exception to raise (the scene reader's, naming its file).
Fail = Callable[[str, str, str], Exception]


def size_problem(path: Path, limit: int) -> str | None:
    """Why ``path`` is too big to read whole (None when it is not): its size against ``limit`` bytes."""
    size = path.stat().st_size
    if size <= limit:
        return None
    return f"{size / MiB:,.0f} MiB, larger than the {limit / MiB:,.0f} MiB this file may be"


def resolution_problem(width: int, height: int) -> str | None:
    """Why a projector image of ``width`` × ``height`` cannot be solved (None when it can)."""
    if max(width, height) > MAX_SIDE:
        return f"{width} × {height}: a side above {MAX_SIDE} pixels"
    if width * height > MAX_PIXELS:
        return f"{width} × {height} = {width * height / 1e6:,.0f} M pixels, above {MAX_PIXELS / 1e6:,.0f} M"
    return None


def check_intrinsics(error: Fail, key: str, resolution, focal, centre) -> None:
    """Focal lengths ``(fx, fy)`` within :data:`FOCAL_RANGE` image widths (heights) and the principal
    point ``(cx, cy)`` within :data:`MAX_PRINCIPAL_OFFSET` of the image, for ``resolution`` (w, h) px."""
    lo, hi = FOCAL_RANGE
    for name, f, side in (("fx", focal[0], resolution[0]), ("fy", focal[1], resolution[1])):
        if not lo * side <= f <= hi * side:
            raise error(f"{key}.{name}", f"{f:g} px for an image {side:g} px wide", f"{lo * side:g} … {hi * side:g} px")
    k = MAX_PRINCIPAL_OFFSET
    for name, c, side in (("cx", centre[0], resolution[0]), ("cy", centre[1], resolution[1])):
        if not -k * side <= c <= (1 + k) * side:
            raise error(
                f"{key}.{name}",
                f"{c:g} px is far outside the image ({side:g} px)",
                f"a principal point within {-k * side:g} … {(1 + k) * side:g} px (lens shift included)",
            )


def check_black_below_white(error: Fail, key: str, Y: np.ndarray) -> None:
    """A LUT's black node (drive 0, 0, 0) darker than its white node (full drive); ``Y`` is the
    luminance of its nodes, (N_r, N_g, N_b) cd/m²."""
    black, white = float(Y[0, 0, 0]), float(Y[-1, -1, -1])
    if not black < white:
        raise error(
            key,
            f"the black node is brighter than the white node (Y {black:.4g} ≥ {white:.4g} cd/m²)",
            "a measurement whose rows match their RGB drive (swapped rows or a wrong RGB column?)",
        )


def check_lab(error: Fail, key: str, Lab: np.ndarray) -> None:
    """A desired CIELAB colour (3,): L* within :data:`LAB_L_RANGE`, |a*|, |b*| within :data:`MAX_AB`."""
    lo, hi = LAB_L_RANGE
    if not lo <= Lab[0] <= hi:
        raise error(key, f"L* = {Lab[0]:g}", f"L* from {lo:g} (black) to {hi:g} (the reference white)")
    if np.max(np.abs(Lab[1:])) > MAX_AB:
        raise error(key, f"a*, b* = {Lab[1]:g}, {Lab[2]:g}", f"|a*|, |b*| ≤ {MAX_AB:g}")
