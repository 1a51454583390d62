"""Nearest-ΔE* fallback for colours outside the gamut (paper Sec. 3.3.2 eq. 14, Sec. 4.3).

For an out-of-gamut pixel q of material k the drive value shown is the one
whose colour ON THE OBJECT at q, ``g(q)·LUT_k(u) + XYZ_amb(q)`` (eq. 4–5),
has the smallest ΔE (CIE 1976 or CIE 2000) to the desired colour:

    u*(q) = argmin_{u ∈ node box} ΔE(Lab(g(q) F(u) + XYZ_amb(q)), Lab_des(q)).    (14)

The paper's kd-tree over the boundary in the LUT's own XYZ finds the
nearest point at unit form factor and no ambient, not this optimum. Here,
built once per TetraLUT and white, a start table (start.py: the ΔE*ab
optimum per voxel without ambient light) gives each pixel its start for
projected Gauss-Newton on the node box with its own g, ambient, white and
metric, and a candidate index (gamut_index) proposes a few boundary samples
that the pixel scores against that optimum, another basin where one is lower
(gamut_kernels; ΔE00 starts from the best candidate). ``brute_force_nearest`` is the reference: a
dense grid of the whole box and a pattern search. docs/gamut.md has the
algorithm and the measured speed and accuracy.
"""

from __future__ import annotations

import numpy as np

from colorstation.errors import ColorstationError
from colorstation.fallback.nearest import reference as gamut_numpy
from colorstation.fallback.nearest import scan as gamut_scan
from colorstation.fallback.nearest.compiled import call_kernel, kernel_arguments
from colorstation.fallback.nearest.index import NO_INTERIOR, interior_index, kernel_grid, nearest_index, subdivided
from colorstation.fallback.nearest.kernels import ITERATIONS
from colorstation.fallback.nearest.start import start_table
from colorstation.invert.forward import forward
from colorstation.vocabulary import DELTA_E

KERNELS = ("numba", "numpy")
"""The CPU kernel sets of the search: the parallel numba kernel and its vectorised numpy reference."""
REFERENCE_SAMPLES = 3
"""Samples per cell and axis of the brute-force reference that serves the "numpy" kernels."""


def _kernels(backend) -> str:
    """The kernel set of ``backend``: a :class:`colorstation.invert.Backend` (its ``search``) or a KERNELS name."""
    name = getattr(backend, "search", backend)
    if name not in KERNELS:
        raise ColorstationError(
            f"the nearest fallback has no {name!r} kernels (it runs on the CPU)",
            key="--backend",
            expected=" | ".join(KERNELS),
        )
    return name


def _pixels(targets, context) -> tuple:
    """Validated, contiguous float64 copies: targets (n, 3), g (n,), ambient, Lab_des (n, 3), metric code."""
    targets = np.asarray(targets, dtype=np.float64)
    if targets.ndim != 2 or targets.shape[1] != 3:
        raise ColorstationError(f"targets have shape {targets.shape}", key="targets", expected="(n, 3)")
    n = targets.shape[0]
    metric = DELTA_E.code(context.metric)
    try:
        g = np.ascontiguousarray(np.broadcast_to(context.g, (n,)), dtype=np.float64)
        ambient = np.ascontiguousarray(np.broadcast_to(context.ambient, (n, 3)), dtype=np.float64)
        Lab_des = np.ascontiguousarray(np.broadcast_to(context.desired_Lab, (n, 3)), dtype=np.float64)
    except ValueError:
        raise ColorstationError(
            "the pixel context does not match the targets",
            key="context",
            expected=f"g ({n},), ambient ({n}, 3), desired_Lab ({n}, 3)",
        ) from None
    return np.ascontiguousarray(targets), g, ambient, Lab_des, metric


def nearest(tetra, targets, context, backend: str = "numba") -> tuple[np.ndarray, np.ndarray]:
    """Eq. 14 for the out-of-gamut pixels of one material.

    Parameters
    ----------
    tetra : TetraLUT of LUT_k
    targets : (n, 3) LUT-space targets (XYZ_des − XYZ_amb) / g of eq. 15, in pixel order
    context : PixelContext (g (n,), ambient (n, 3), desired_Lab (n, 3), XYZ_n (3,), metric)
    backend : "numba" (parallel kernel) or "numpy" (vectorised reference, same algorithm)

    Returns
    -------
    u : (n, 3) node coordinates of the smallest ΔE on the object; NaN where
        g, ambient or desired_Lab is not finite or g ≤ 0. An in-gamut target
        gets its inversion, to the Gauss-Newton tolerance.
    XYZ : (n, 3) LUT-space forward(tetra, u)
    """
    u, XYZ, _ = nearest_with_delta_E(tetra, targets, context, backend)
    return u, XYZ


def nearest_with_delta_E(tetra, targets, context, backend: str = "numba") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As :func:`nearest`, also returning ΔE (n,) on the object at u (the metric of ``context``).

    The numba kernels search from the index's candidates; the "numpy" kernels are the brute-force
    reference (:func:`brute_force_nearest`, slow: for tests and checks, not for frames).
    """
    kernels = _kernels(backend)
    targets, g, ambient, Lab_des, metric = _pixels(targets, context)
    n = targets.shape[0]
    if kernels == "numpy":
        u, de = (
            brute_force_nearest(tetra, context, samples_per_cell=REFERENCE_SAMPLES, backend="numpy")
            if n
            else (
                np.empty((0, 3)),
                np.empty(0),
            )
        )
        XYZ = np.full((n, 3), np.nan)
        ok = np.all(np.isfinite(u), axis=1)
        XYZ[ok] = forward(tetra, u[ok])
        return u, XYZ, de
    index = nearest_index(tetra, context.XYZ_n)
    inner = interior_index(tetra, context.XYZ_n) if metric == DELTA_E.code("CIE 2000") else NO_INTERIOR
    u, XYZ, de = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
    if n:
        starts = start_table(tetra, context.XYZ_n, context.metric)
        out = (u, XYZ, de)
        arguments = kernel_arguments(targets, g, ambient, Lab_des, metric, index, starts, inner, ITERATIONS, out)
        call_kernel(arguments, DELTA_E.validate(context.metric))
    return u, XYZ, de


def brute_force_nearest(
    tetra, context, samples_per_cell: int = 5, backend: str = "numba"
) -> tuple[np.ndarray, np.ndarray]:
    """Reference optimum of eq. 14: a dense grid of the whole node box, then local polishing.

    The grid holds every node and ``samples_per_cell − 1`` points inside each
    cell per axis (56³ ≈ 176 000 points for 12 nodes at 5); the best sample
    of each pixel is polished by a pattern search over its 26 neighbours with
    halving steps, on the same model and metric. Assumes nothing about where
    the optimum lies (boundary or interior).

    Returns
    -------
    u : (n, 3) node coordinates; ΔE : (n,) on the object at u
    """
    kernel = gamut_scan.brute_force_kernel if _kernels(backend) == "numba" else gamut_numpy.brute_force_numpy
    _, g, ambient, Lab_des, metric = _pixels(np.zeros((np.size(context.g), 3)), context)
    grid, XYZ, box = kernel_grid(tetra)
    axes = [subdivided(a, samples_per_cell) for a in tetra.nodes]
    grid_u = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    grid_XYZ = forward(tetra, grid_u)
    step = max(float(np.diff(a).max()) for a in axes)
    n = g.shape[0]
    u, de = np.empty((n, 3)), np.empty(n)
    kernel(
        grid_u,
        grid_XYZ,
        g,
        ambient,
        Lab_des,
        np.asarray(context.XYZ_n, dtype=np.float64),
        metric,
        grid,
        XYZ,
        box,
        step,
        u,
        de,
    )
    return u, de
