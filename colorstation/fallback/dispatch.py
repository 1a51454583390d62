"""What a pixel shows when its colour is outside the gamut (paper Sec. 3.3.2).

``black`` is the paper's first option; ``clip`` keeps the hue line from the
pixel's own black level towards the target and takes the last in-gamut point
on it; ``nearest`` (eq. 14, in colorstation.fallback.nearest.search) finds the drive value of
smallest ΔE* on the object. All work in LUT_k space on the linear-light
coordinates ``u`` and return them with the LUT-space XYZ they produce.
"""

from __future__ import annotations

import numpy as np

from colorstation.errors import ColorstationError
from colorstation.invert import forward, get_backend, invert
from colorstation.vocabulary import OUT_OF_GAMUT

# Bisection steps along the clip line: 2⁻²⁴ of the line is far below a ΔE of 0.01.
CLIP_STEPS = 24


def fallback_black(tetra, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drive black (u = 0) everywhere; returns (u (n,3), LUT XYZ (n,3))."""
    u = np.zeros((len(targets), 3))
    # u = 0 is the first node, the LUT's black: read once, not interpolated at every pixel
    return u, np.repeat(tetra.XYZ[:1, 0, 0], len(u), axis=0)


def fallback_clip(tetra, targets: np.ndarray, backend="numba") -> tuple[np.ndarray, np.ndarray]:
    """Last in-gamut point on the segment from LUT black B to each target T (n, 3).

    Bisection on t ∈ [0, 1] of B + t (T − B); B itself (u = 0) is a vertex of
    the gamut, so a solution always exists.
    """
    n = len(targets)
    u = np.zeros((n, 3))
    if n == 0:
        return u, np.zeros((0, 3))
    black = forward(tetra, np.zeros((1, 3)))[0]
    lo = np.zeros(n)
    hi = np.ones(n)
    direction = np.asarray(targets, dtype=np.float64) - black
    for _ in range(CLIP_STEPS):
        mid = (lo + hi) / 2
        coords, found = invert(tetra, black + mid[:, None] * direction, backend=backend)
        lo = np.where(found, mid, lo)
        hi = np.where(found, hi, mid)
        u[found] = coords[found]
    return u, forward(tetra, u)


def apply_fallback(mode: str, tetra, targets: np.ndarray, context, backend="numba"):
    """Dispatch to a fallback; ``context`` carries per-pixel data for ``nearest``.

    ``context`` is a :class:`colorstation.fallback.nearest.search.PixelContext` (form factor,
    ambient, desired Lab, white, metric) — needed because the nearest colour
    is nearest ON THE OBJECT at that pixel, not in LUT space.
    """
    if mode == "black":
        return fallback_black(tetra, targets)
    if mode == "clip":
        return fallback_clip(tetra, targets, backend)
    if mode == "nearest":
        try:
            from colorstation.fallback.nearest.search import nearest
        except ImportError:
            raise ColorstationError(
                "--out-of-gamut nearest is not available in this build", key="--out-of-gamut", expected="black or clip"
            ) from None
        return nearest(tetra, targets, context, backend=get_backend(backend) if isinstance(backend, str) else backend)
    OUT_OF_GAMUT.validate(mode)
    raise AssertionError(f"{mode!r} is in OUT_OF_GAMUT but has no fallback here")


class PixelContext:
    """Per-pixel data of the out-of-gamut pixels of one material.

    g : (n,) form factor (eq. 4–5), ambient : (n, 3) XYZ_amb in cd/m²,
    desired_Lab : (n, 3), XYZ_n : (3,) reference white, metric : ΔE formula.
    The colour on the object of LUT-space XYZ ``X`` is ``g·X + ambient``.
    """

    __slots__ = ("g", "ambient", "desired_Lab", "XYZ_n", "metric")

    def __init__(self, g, ambient, desired_Lab, XYZ_n, metric="CIE 1976"):
        self.g = np.asarray(g, dtype=np.float64)
        self.ambient = np.asarray(ambient, dtype=np.float64)
        self.desired_Lab = np.asarray(desired_Lab, dtype=np.float64)
        self.XYZ_n = np.asarray(XYZ_n, dtype=np.float64)
        self.metric = metric
