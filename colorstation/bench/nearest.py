"""A synthetic non-additive LUT, random out-of-gamut pixels, and the nearest-fallback benchmark.

``bench_nearest(n)`` is what ``colorstation bench`` calls for the fallback:
it times ``gamut.nearest`` on the out-of-gamut pixels of a frame-like image
and on unrelated random pixels, and compares a random subset of each with
``gamut.brute_force_nearest`` on the same model. Its peer, timed on the same
pixels in the same run, is the paper's fallback (Sec. 4.3): a kd-tree over
about 256·256·6 boundary colours in the LUT's own XYZ (:func:`paper_kdtree`).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial import cKDTree

from colorstation.colorimetry import Lab_to_XYZ, XYZ_to_Lab, delta_E
from colorstation.fallback.dispatch import PixelContext
from colorstation.fallback.nearest.index import boundary_samples, nearest_index
from colorstation.fallback.nearest.search import brute_force_nearest, nearest, nearest_with_delta_E
from colorstation.fallback.nearest.start import start_table
from colorstation.invert import invert
from colorstation.invert.forward import forward
from colorstation.invert.tetra import TetraLUT

SYNTHETIC_NODES = np.array([0.0, 0.012, 0.035, 0.07, 0.12, 0.19, 0.28, 0.39, 0.52, 0.67, 0.83, 1.0])
"""Non-uniform linear-light nodes, denser towards black like a measured gamma-spaced ramp."""
SRGB_PRIMARIES = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
"""Columns: XYZ of the R, G, B primaries at unit white luminance (IEC 61966-2-1)."""
WHITE_SEGMENT = np.array([0.97, 1.0, 1.12])
"""XYZ of the white-segment boost per unit Y (a cooler white than the primaries' sum)."""
D65_WHITE = np.array([95.047, 100.0, 108.883])
"""Reference white of the synthetic pixels, cd/m²."""
PAPER_PER_CELL = 23
"""Boundary samples per cell and axis of the paper's kd-tree: 254 per axis on the 12 synthetic nodes,
about the paper's 256·256·6 interpolated boundary colours."""
PEER_PIXELS = 5000
"""Pixels of each case the kd-tree peer is timed on: a target far outside the gamut makes a query
visit much of the tree (~0.3 ms of CPU), so the peer on all of them would take minutes."""
FRAME_COLOURS = np.array([[45.0, 78.0, 58.0], [72.0, -80.0, 62.0], [32.0, 38.0, -88.0]])
"""Desired L*a*b* of the three materials of :func:`frame_pixels`: saturated red, green and violet."""


def synthetic_XYZ(u: np.ndarray, white_Y: float = 500.0) -> np.ndarray:
    """XYZ (..., 3) of a smooth non-additive projector at linear coordinates u (..., 3).

    Each channel leaks into the other two (c_j = u_j + 0.04 Σ_{i≠j} u_i^0.6,
    so primaries desaturate towards black), output saturates
    (h(c) = 1.25 c / (1 + 0.25 c)), a white segment adds 0.3 of the power
    mean (exponent −6, a smooth minimum) of the channels, and a black level
    of 0.2 % of white is always there. Scaled to Y = ``white_Y`` at u = 1.
    """
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    leak = u**0.6
    c = u + 0.04 * (leak.sum(axis=-1, keepdims=True) - leak)
    h = 1.25 * c / (1.0 + 0.25 * c)
    with np.errstate(divide="ignore"):
        smooth_min = np.where(np.all(u > 0, axis=-1), np.mean(u**-6.0, axis=-1) ** (-1 / 6), 0.0)
    XYZ = h @ SRGB_PRIMARIES.T + 0.3 * smooth_min[..., None] * WHITE_SEGMENT
    XYZ_white = (1.25 * 1.08 / (1.0 + 0.25 * 1.08)) * SRGB_PRIMARIES.sum(axis=1) + 0.3 * WHITE_SEGMENT
    black = 0.002 * XYZ_white
    return (XYZ + black) * (white_Y / (XYZ_white[1] + black[1]))


def synthetic_tetra(nodes: np.ndarray = SYNTHETIC_NODES, white_Y: float = 500.0) -> TetraLUT:
    """TetraLUT of :func:`synthetic_XYZ` on ``nodes`` per channel (12 non-uniform by default)."""
    grid = np.stack(np.meshgrid(nodes, nodes, nodes, indexing="ij"), axis=-1)
    return TetraLUT.build((nodes, nodes, nodes), synthetic_XYZ(grid, white_Y))


def random_pixels(
    tetra: TetraLUT, n: int, seed: int = 0, metric: str = "CIE 1976", XYZ_n: np.ndarray = D65_WHITE
) -> tuple[np.ndarray, PixelContext]:
    """n pixels of varied g (0.04–0.3), tinted ambient (0–12 % of Y_n) and desired colours.

    Half the desired colours are drawn anywhere in L* 2–100, |a*|, |b*| ≤ 110;
    half are the on-object colour of a random boundary point pushed 0–25 ΔE*
    away in a random Lab direction (just out of gamut, the common case).

    Returns
    -------
    targets : (n, 3) LUT-space targets of eq. 15; pixels : fallback.PixelContext
    """
    rng = np.random.default_rng(seed)
    g = rng.uniform(0.04, 0.3, n)
    tint = 1.0 + rng.uniform(-0.25, 0.25, (n, 3))
    ambient = rng.uniform(0.0, 0.12, n)[:, None] * XYZ_n * tint
    far = np.stack([rng.uniform(2, 100, n), rng.uniform(-110, 110, n), rng.uniform(-110, 110, n)], axis=1)
    u = rng.random((n, 3))
    face = rng.integers(0, 3, n)
    u[np.arange(n), face] = rng.integers(0, 2, n).astype(float)
    edge = XYZ_to_Lab(g[:, None] * forward(tetra, u) + ambient, XYZ_n)
    push = rng.normal(size=(n, 3))
    push *= rng.uniform(0, 25, n)[:, None] / np.linalg.norm(push, axis=1, keepdims=True)
    Lab = np.where((np.arange(n) % 2 == 0)[:, None], far, edge + push)
    targets = (Lab_to_XYZ(Lab, XYZ_n) - ambient) / g[:, None]
    return targets, PixelContext(g, ambient, Lab, XYZ_n, metric)


def frame_pixels(
    tetra: TetraLUT, n: int, seed: int = 0, metric: str = "CIE 1976", XYZ_n: np.ndarray = D65_WHITE
) -> tuple[np.ndarray, PixelContext]:
    """The out-of-gamut pixels of an n-pixel image region, in row order, as a frame passes them.

    1400 columns; three materials side by side, each with one saturated
    desired colour (FRAME_COLOURS); g (0.04–0.3) and a tinted ambient (2–10 %
    of Y_n) vary smoothly across the image. Only the pixels whose target
    invert() cannot find are kept, as compensate.py passes them.
    """
    width = 1400
    height = max(1, n // width)
    y, x = np.mgrid[0:height, 0:width].reshape(2, -1) / np.array([[max(height - 1, 1)], [width - 1]])
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, 3)
    g = 0.04 + 0.26 * (0.5 + 0.5 * np.sin(3.1 * x + 1.7 * y + phase[0]) * np.cos(2.3 * x - 1.1 * y))
    tint = 1.0 + 0.2 * np.stack([np.sin(2 * x + phase[1]), np.cos(3 * y + phase[2]), np.sin(x + y)], axis=1)
    ambient = (0.02 + 0.08 * x * y)[:, None] * XYZ_n * tint
    Lab = FRAME_COLOURS[np.minimum((3 * x).astype(int), 2)]
    targets = (Lab_to_XYZ(Lab, XYZ_n) - ambient) / g[:, None]
    out = ~invert(tetra, targets)[1]
    return targets[out], PixelContext(g[out], ambient[out], Lab[out], XYZ_n, metric)


def paper_kdtree(tetra: TetraLUT) -> tuple[cKDTree, np.ndarray]:
    """The paper's nearest fallback (Menk & Koch Sec. 4.3) as a peer: a kd-tree over the boundary of
    the node box in the LUT's XYZ; a target T (eq. 15) takes the node coordinates (m, 3) of the
    boundary colour nearest T, at unit form factor and without ambient light."""
    u = boundary_samples(tetra.nodes, PAPER_PER_CELL)
    return cKDTree(forward(tetra, u)), u


def bench_nearest(
    n: int = 1_000_000, reference: int = 2000, metric: str = "CIE 1976", backend: str = "numba", seed: int = 0
) -> dict:
    """Throughput of ``gamut.nearest`` and its accuracy against the brute-force optimum.

    Two cases on the synthetic 12³ LUT: ``frame`` (:func:`frame_pixels`, the
    out-of-gamut pixels of an n-pixel image, coherent like a real frame's)
    and ``random`` (:func:`random_pixels`, n unrelated pixels, the worst case).

    Parameters
    ----------
    n : image pixels of the frame case, pixels of the random case
    reference : pixels of each case, drawn at random, also solved by brute_force_nearest
    metric, backend : as for ``gamut.nearest``

    Returns
    -------
    dict: ``metric``, ``backend``, ``index_build_s`` (the index and the start table, or their loading
    from the disk cache), ``mpx_per_s`` and ``pixels`` of the frame case, ``within_0_3`` (the lower of
    the two cases), and
    ``cases``: per case ``pixels``, ``mpx_per_s`` (out-of-gamut pixels per
    second, best of three runs, index built), ``reference_pixels``,
    ``within_0_3`` (share with ΔE ≤ brute-force ΔE + 0.3), ``excess_p99``,
    ``excess_max`` (ΔE − brute-force ΔE), ``mean_delta_E``, and the peer's
    ``paper_kdtree_mpx_per_s`` (one query of PEER_PIXELS of them on both cores),
    ``paper_kdtree_within_0_3`` (its on-object ΔE against the same brute force) and
    ``ratio_vs_paper_kdtree`` (our pixels per second ÷ the peer's); ``paper_kdtree_points``.
    """
    tetra = synthetic_tetra()
    t0 = time.perf_counter()
    nearest_index(tetra, D65_WHITE)
    start_table(tetra, D65_WHITE, metric)
    build = time.perf_counter() - t0
    tree, tree_u = paper_kdtree(tetra)
    rng = np.random.default_rng(seed)
    cases = {}
    for name, (targets, pixels) in (
        ("frame", frame_pixels(tetra, n, seed, metric)),
        ("random", random_pixels(tetra, n, seed, metric)),
    ):
        m = len(targets)
        warm = min(m, 1000)
        nearest(tetra, targets[:warm], _subset(pixels, slice(0, warm)), backend)  # compile / load cache
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            nearest(tetra, targets, pixels, backend)
            times.append(time.perf_counter() - t0)
        timed = targets[: min(m, PEER_PIXELS)]
        t0 = time.perf_counter()
        tree.query(timed, workers=-1)
        peer_s = time.perf_counter() - t0
        _, _, de = nearest_with_delta_E(tetra, targets, pixels, backend)
        rows = np.sort(rng.choice(m, min(m, reference), replace=False))
        optimum = brute_force_nearest(tetra, _subset(pixels, rows))[1]
        excess = de[rows] - optimum
        pick = tree.query(targets[rows], workers=-1)[1]
        peer_Lab = XYZ_to_Lab(pixels.g[rows, None] * forward(tetra, tree_u[pick]) + pixels.ambient[rows], pixels.XYZ_n)
        peer_excess = delta_E(peer_Lab, pixels.desired_Lab[rows], metric) - optimum
        cases[name] = {
            "pixels": m,
            "mpx_per_s": m / min(times) / 1e6,
            "reference_pixels": int(rows.size),
            "within_0_3": float(np.mean(excess <= 0.3)),
            "excess_p99": float(np.percentile(excess, 99)),
            "excess_max": float(excess.max()),
            "mean_delta_E": float(de.mean()),
            "paper_kdtree_mpx_per_s": len(timed) / peer_s / 1e6,
            "paper_kdtree_within_0_3": float(np.mean(peer_excess <= 0.3)),
            "ratio_vs_paper_kdtree": (m / min(times)) / (len(timed) / peer_s),
        }
    return {
        "metric": metric,
        "backend": backend,
        "index_build_s": build,
        "paper_kdtree_points": len(tree_u),
        "pixels": cases["frame"]["pixels"],
        "mpx_per_s": cases["frame"]["mpx_per_s"],
        "within_0_3": min(c["within_0_3"] for c in cases.values()),
        "cases": cases,
    }


def _subset(pixels: PixelContext, rows) -> PixelContext:
    return PixelContext(pixels.g[rows], pixels.ambient[rows], pixels.desired_Lab[rows], pixels.XYZ_n, pixels.metric)
