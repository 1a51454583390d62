"""Exact inversion of an RGB→XYZ LUT by tetrahedral barycentric coordinates.

Paper section 3.3.1 (eq. 7–10) and Algorithm 1 (section 4.2). Build a
``TetraLUT`` once per LUT, then ``invert`` every frame::

    tlut = TetraLUT.build(nodes, XYZ)
    coords, found = invert(tlut, targets)          # targets (n, 3) XYZ
    XYZ_back = forward(tlut, coords[found])

Selection rule. A target is found when some tetrahedron holds it with
α, β, γ ≥ −ε and α + β + γ ≤ 1 + ε (ε = ``TOL.inside_float64``; a float32
device uses ``TOL.inside_float32``). When several do (a target on a shared
face or edge, or in a folded LUT where tetrahedra overlap), the one with the
largest min(α, β, γ, 1 − α − β − γ) wins, ties to the lowest tetrahedron
index (see ``tetra.py`` for the numbering); all backends follow this rule,
so they agree up to rounding. Coordinates are clipped to the node range.

Backends (``BACKENDS``): "numpy", the brute-force reference; "numba",
parallel over pixels through the bin index; "opencl", the same algorithm
in ``invert.cl``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np

from colorstation.errors import InversionError
from colorstation.invert.forward import forward
from colorstation.invert.tetra import TetraLUT
from colorstation.invert.tolerances import TOL, InversionTolerances

__all__ = [
    "BACKENDS",
    "Backend",
    "get_backend",
    "TOL",
    "InversionError",
    "InversionTolerances",
    "TetraLUT",
    "available_backends",
    "forward",
    "invert",
    "invert_with_tetra",
]


def _numpy(tlut, targets):
    from colorstation.invert.reference import invert_numpy

    return invert_numpy(tlut, targets)


def _numba(tlut, targets):
    from colorstation.invert.numba_backend import invert_numba

    return invert_numba(tlut, targets)


def _opencl(tlut, targets):
    from colorstation.invert.opencl_backend import invert_opencl

    return invert_opencl(tlut, targets)


BACKENDS: dict[str, Callable[[TetraLUT, np.ndarray], tuple[np.ndarray, np.ndarray]]] = {
    "numpy": _numpy,
    "numba": _numba,
    "opencl": _opencl,
}
"""name → function(tlut, targets (n, 3) float64) -> (coords (n, 3), tetra (n,) int32, −1 = not found)."""


def available_backends() -> list[str]:
    """Backends usable here: numpy and numba always, opencl when a device is found."""
    names = ["numpy", "numba"]
    try:
        from colorstation.invert.opencl_backend import find_devices

        if find_devices():
            names.append("opencl")
    except InversionError:  # pyopencl not importable
        pass
    return names


@dataclass(frozen=True)
class Backend:
    """The kernels a solver runs with, fixed when it is built (as OpenColorIO fixes a processor's).

    name : the exact inversion's kernels: "numba", "opencl" or "numpy"
    search : the kernels of the CPU-only searches (the nearest fallback): "numba", or "numpy" with the
        numpy reference; with "opencl" the inversion runs on the device and the search on numba (same results)
    """

    name: str
    search: str

    def invert_flat(self, tlut: TetraLUT, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(coords (n, 3), tetra (n,) int32) of contiguous float64 targets (n, 3)."""
        return BACKENDS[self.name](tlut, targets)


@cache
def get_backend(name: str = "numba") -> Backend:
    """The :class:`Backend` called ``name`` (colorstation.vocabulary.BACKENDS); "opencl" needs a device now.

    >>> get_backend("numpy")
    Backend(name='numpy', search='numpy')
    """
    from colorstation.vocabulary import BACKENDS as NAMES

    name = NAMES.validate(name, error=InversionError)
    if name == "opencl":
        from colorstation.invert.opencl_backend import find_devices

        if not find_devices():
            raise InversionError(
                "no OpenCL device found", key="--backend", expected="numba or numpy, or an OpenCL driver"
            )
    return Backend(name, "numpy" if name == "numpy" else "numba")


def _backend(backend: Backend | str) -> Backend:
    return backend if isinstance(backend, Backend) else get_backend(backend)


def invert_with_tetra(tlut: TetraLUT, targets, backend: Backend | str = "numba") -> tuple[np.ndarray, np.ndarray]:
    """``invert`` that also returns the chosen tetrahedron.

    Returns
    -------
    coords : (..., 3) float64
        Node coordinates, NaN where not found.
    tetra : (...,) int32
        Index of the chosen tetrahedron, −1 where not found.
    """
    backend = _backend(backend)
    targets = np.asarray(targets, dtype=np.float64)
    if targets.shape[-1:] != (3,):
        raise InversionError(f"targets have shape {targets.shape}", key="targets", expected="(..., 3) XYZ")
    flat = np.ascontiguousarray(targets.reshape(-1, 3))
    coords, tetra = backend.invert_flat(tlut, flat)
    return coords.reshape(targets.shape), tetra.reshape(targets.shape[:-1])


def invert(tlut: TetraLUT, targets, backend: Backend | str = "numba") -> tuple[np.ndarray, np.ndarray]:
    """Node coordinates of every target XYZ, by exact tetrahedral inversion (eq. 7–10).

    Parameters
    ----------
    tlut : TetraLUT
        Built once per LUT.
    targets : (n, 3) float (any leading shape)
        Desired XYZ in the unit of the LUT. NaN rows are not found.
    backend : :class:`Backend`, or its name ("numba", "opencl", "numpy") for a one-off call

    Returns
    -------
    coords : (n, 3) float64
        Node coordinates (drive values), NaN where not found.
    found : (n,) bool
        The target lies in the gamut (within ε), see the module docstring.

    Raises
    ------
    InversionError
        Unknown backend, malformed targets, or no OpenCL device for "opencl".
    """
    coords, tetra = invert_with_tetra(tlut, targets, backend)
    return coords, tetra >= 0
