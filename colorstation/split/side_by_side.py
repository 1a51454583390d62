"""Two projectors without a split (``--method matrix|none``): each solved alone, predicted together.

The baselines have no split (paper Sec. 6 is the LUT method's), but both
images light the overlap, so an honest prediction there (issue 12) counts
each pixel's own light, its partner pixel's (the split's correspondence)
and the room's.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from colorstation.solve.frame import MASK_FALLBACK, MASK_OVERLAP, ProjectorFrame, SolveOptions
from colorstation.solve.pixels import scaled_intrinsics
from colorstation.split.correspondence import partner_rows
from colorstation.split.points import overlap_points
from colorstation.split.predict import predict


def solve_side_by_side(
    station, names, variant: str, options: SolveOptions, poses: dict | None = None, *, scale: float = 1.0
) -> dict[str, ProjectorFrame]:
    """Two projectors solved each alone (``--method matrix|none`` have no split), predicted together.

    Both images light the overlap, so there each pixel's prediction is its
    own light plus its partner pixel's (correspondence as the split's) and
    the room's, eq. 4–5 for both; an overlap pixel is class 3 only where that
    is within ``SOLVED_DELTA_E`` of the desired colour, class 2 otherwise.
    """
    names, poses = list(names), poses or {}
    luts = [station.luts(name) for name in names]
    geo = [station.geometry(name, poses.get(name), scale) for name in names]
    offset = station.lightness_offset(names, variant, options, poses, dict(zip(names, geo)))
    options = replace(options, lightness_offset=offset)
    frames = [station.solve(name, variant, options, geometry=geo[i]) for i, name in enumerate(names)]
    intr = [scaled_intrinsics(station.scene.projectors[name].intrinsics, scale) for name in names]
    partner = [partner_rows(geo[0], geo[1], intr[1]), partner_rows(geo[1], geo[0], intr[0])]
    u = [
        lut.linear(np.clip(np.nan_to_num(f.rgb.reshape(-1, 3)[g.index].astype(np.float64)), 0.0, 1.0))
        for lut, f, g in zip(luts, frames, geo)
    ]
    for i in (0, 1):
        P = overlap_points(station, luts, i, variant, options, geo[i], geo[1 - i], partner[i])
        if P.rows.size == 0:
            continue
        predicted = predict(luts, P, i, u, options)
        pixels = geo[i].index[P.rows]
        frames[i].delta_E.reshape(-1)[pixels] = predicted.dE
        frames[i].achieved_Lab.reshape(-1, 3)[pixels] = predicted.Lab
        frames[i].mask.reshape(-1)[pixels] = np.where(predicted.solved, MASK_OVERLAP, MASK_FALLBACK)
        frames[i].warnings += (
            f"--method {options.method} has no split: {names[i]} and {names[1 - i]} both light "
            f"{P.rows.size} overlap pixels, predicted with both projectors' light",
        )
    return dict(zip(names, frames))
