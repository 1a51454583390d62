"""A synthetic non-additive projector LUT and image-like inversion targets.

Used by ``colorstation bench invert`` and the inversion tests. The projector
model is smooth and invertible but far from a matrix: per-channel tone
curves, channel crosstalk, a compressive total-light term and a white boost
(the product of the three channels, like a DLP's white segment), on top of a
black level. Nodes are non-uniform (denser near black).
"""

from __future__ import annotations

import numpy as np

GAMMA = np.array([2.2, 2.1, 2.35])
"""Tone-curve exponents of R, G, B."""

PRIMARIES = np.array([[41.2, 35.8, 18.0], [21.3, 71.5, 7.2], [1.9, 11.9, 95.0]])
"""(3, 3) XYZ (cd/m²) of full R, G, B in columns before crosstalk and compression."""

CROSSTALK = np.array([[1.0, 0.06, 0.02], [0.05, 1.0, 0.04], [0.01, 0.05, 1.0]])
"""(3, 3) linear-light leak between channels (row: lit channel, column: driven channel)."""

WHITE_BOOST = np.array([28.0, 30.0, 31.0])
"""XYZ (cd/m²) added at full white by the white segment, ∝ l_r l_g l_b."""

BLACK = np.array([0.30, 0.32, 0.36])
"""XYZ (cd/m²) of drive (0, 0, 0)."""

NODE_EXPONENTS = (1.4, 1.3, 1.5)
"""Nodes of axis a are linspace(0, 1, N)**NODE_EXPONENTS[a]."""


def synthetic_XYZ(drive: np.ndarray) -> np.ndarray:
    """XYZ of the synthetic projector, cd/m².

    Parameters
    ----------
    drive : (..., 3) float in [0, 1]

    Returns
    -------
    (..., 3) float64
    """
    l = np.clip(np.asarray(drive, dtype=np.float64), 0.0, 1.0) ** GAMMA
    mixed = l @ CROSSTALK.T
    compress = 1.0 - 0.12 * mixed.mean(axis=-1, keepdims=True)  # sub-additive at high light
    boost = np.prod(l, axis=-1, keepdims=True)
    return BLACK + compress * (mixed @ PRIMARIES.T) + boost * WHITE_BOOST


def synthetic_lut(grid: int = 12) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """Non-uniform nodes and the (grid, grid, grid, 3) table of ``synthetic_XYZ``."""
    t = np.linspace(0.0, 1.0, grid)
    nodes = tuple(t**e for e in NODE_EXPONENTS)
    drive = np.stack(np.meshgrid(*nodes, indexing="ij"), axis=-1)
    return nodes, synthetic_XYZ(drive)


def image_shape(n_pixels: int) -> tuple[int, int]:
    """(height, width) of a 4:3 image with at least n_pixels (1400 × 1050 for 1 470 000)."""
    h = max(1, int(round(np.sqrt(n_pixels * 3 / 4))))
    return h, -(-n_pixels // h)


def coherent_targets(tlut, n_pixels: int, out_fraction: float = 0.1):
    """Image-like targets: smooth gradients, flat regions, out-of-gamut blobs.

    In-gamut targets are ``forward(tlut, c)`` of a smooth coordinate image c
    (gradients in R and G, a wave in B, plus flat discs at saturated, dark,
    white and gamut-surface colours). The ``out_fraction`` of pixels under
    the highest values of a smooth blob field are replaced by out-of-gamut
    colours, a third of each kind by image column:

    - highlights brighter than the LUT's brightest node (every gamut colour
      is a convex mix of node XYZ, so its Y is at most the largest node Y);
    - colours beyond green whose chromaticity lies outside the hull of all
      node chromaticities (impossible for a positive mix of node XYZ);
    - colours just beyond the gamut surface (the R = 1, G = 1 or B = 0 face
      extrapolated by 3 % of the drive range); these fall inside the bin
      index, and each is checked out of gamut by the brute-force reference.

    Parameters
    ----------
    tlut : TetraLUT
    n_pixels : int
    out_fraction : float in [0, 1)

    Returns
    -------
    targets : (n, 3) float64 XYZ
    truth : (n, 3) float64 node coordinates (NaN where out of gamut)
    in_gamut : (n,) bool
    """
    from scipy.spatial import Delaunay

    from colorstation.invert.forward import forward

    h, w = image_shape(n_pixels)
    y, x = np.mgrid[0:h, 0:w]
    x, y = (x + 0.5) / w, (y + 0.5) / h
    c = np.stack([0.05 + 0.9 * x, 0.05 + 0.9 * y, 0.5 + 0.45 * np.sin(3 * np.pi * x) * np.cos(2 * np.pi * y)], axis=-1)
    for cx, cy, r, value in [
        (0.2, 0.3, 0.08, (0.9, 0.1, 0.1)),
        (0.7, 0.2, 0.06, (0.02, 0.02, 0.03)),
        (0.5, 0.7, 0.07, (1.0, 1.0, 1.0)),
        (0.85, 0.8, 0.05, (0.3, 1.0, 0.0)),
        (0.35, 0.85, 0.06, (0.0, 0.4, 0.8)),
    ]:
        c[(x - cx) ** 2 + ((y - cy) * h / w) ** 2 < r * r] = value
    lo, hi = tlut.node_bounds
    c = (lo + c * (hi - lo)).reshape(-1, 3)[:n_pixels]
    targets = forward(tlut, c)
    x, y = x.reshape(-1)[:n_pixels], y.reshape(-1)[:n_pixels]
    blobs = (
        np.exp(-((x - 0.3) ** 2 + (y - 0.6) ** 2) / 0.01)
        + np.exp(-((x - 0.75) ** 2 + (y - 0.45) ** 2) / 0.008)
        + 0.3 * np.sin(7 * x + 5 * y)
    )
    out = blobs > np.quantile(blobs, 1.0 - out_fraction) if out_fraction > 0 else np.zeros(n_pixels, bool)
    third = np.quantile(x[out], [1 / 3, 2 / 3]) if out.any() else (0.0, 0.0)
    bright, saturated = out & (x < third[0]), out & (x >= third[0]) & (x < third[1])
    surface = out & ~bright & ~saturated
    targets[bright] = tlut.XYZ[-1, -1, -1] * (1.1 + 0.3 * x[bright, None])
    if np.any(targets[bright, 1] <= tlut.XYZ[..., 1].max()):
        raise ValueError("highlight targets must be brighter than every node")
    xy_out = np.array([0.07, 0.80]) + np.outer(x[saturated] - 0.5, [0.02, -0.05])
    if np.any(Delaunay(_chromaticity(tlut.XYZ.reshape(-1, 3))).find_simplex(xy_out) >= 0):
        raise ValueError("saturated targets must lie outside the node chromaticities")
    Y = tlut.XYZ[..., 1].max() * (0.2 + 0.5 * y[saturated])
    targets[saturated] = np.stack(
        [xy_out[:, 0] / xy_out[:, 1] * Y, Y, (1 - xy_out.sum(axis=1)) / xy_out[:, 1] * Y], axis=1
    )
    targets[surface] = _beyond_surface(tlut, x[surface], y[surface])
    truth = np.where(out[:, None], np.nan, c)
    return targets, truth, ~out


def _beyond_surface(tlut, x: np.ndarray, y: np.ndarray, levels: int = 24) -> np.ndarray:
    """(k, 3) XYZ 3 % of the drive range beyond a gamut face, on a coarse image grid.

    The colours are quantised to ``levels`` per image axis (flat patches, as
    in an image) so that the brute-force check runs on few unique colours.
    """
    from colorstation.invert.forward import forward
    from colorstation.invert.reference import invert_numpy

    lo, hi = tlut.node_bounds
    qx, qy = np.floor(x * levels) / levels, np.floor(y * levels) / levels
    key = np.unique(np.stack([qx, qy], axis=1), axis=0, return_inverse=True)
    (ux, uy), inverse = key[0].T, key[1].reshape(-1)
    face = np.arange(ux.size) % 3
    s = np.stack([0.1 + 0.8 * ux, 0.1 + 0.8 * uy], axis=1)
    # drive on the face: R = 1, G = 1 or B = 0, the two other channels from the grid
    d = np.where(
        face[:, None] == 0,
        np.column_stack([np.ones_like(ux), s]),
        np.where(
            face[:, None] == 1,
            np.column_stack([s[:, 0], np.ones_like(ux), s[:, 1]]),
            np.column_stack([s, np.zeros_like(ux)]),
        ),
    )
    step = np.zeros_like(d)
    step[np.arange(ux.size), face] = np.where(face == 2, 0.03, -0.03)
    on, inside = forward(tlut, lo + d * (hi - lo)), forward(tlut, lo + (d + step) * (hi - lo))
    XYZ = on + (on - inside)  # the face's own slope, continued outward
    _, found = invert_numpy(tlut, XYZ)
    if np.any(found >= 0):
        raise ValueError("beyond-surface targets must lie outside the gamut")
    return XYZ[inverse]


def _chromaticity(XYZ: np.ndarray) -> np.ndarray:
    """(n, 2) x, y of XYZ with positive sum."""
    return XYZ[:, :2] / XYZ.sum(axis=1, keepdims=True)
