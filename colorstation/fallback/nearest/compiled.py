"""The nearest kernel's one signature, so that a second process can compile it ahead (cache.precompile).

The kernel's compilation is half of a first demo's (~30 s of CPU). A command
that falls back to ``nearest`` calls :func:`precompile` before it loads its
scene; when numba's cache lacks the kernel, a helper process compiles it
while this process compiles the ray caster and inversion, and the search
(:func:`call_kernel`) waits for it before its first call.

That works only if the helper compiles the signature the search calls, so
the search passes its arguments through :func:`kernel_arguments`, which
fixes their types: the pixels' and the indices' arrays read-only and
C-contiguous, the outputs writable, the scalars Python numbers. The
signature is that of the same function's result on placeholders
(:func:`signature`), never a list of types written out.
"""

from __future__ import annotations

import functools
import inspect
from types import SimpleNamespace

import numpy as np

NAME = "nearest"
"""The helper's name (cache.precompile)."""
PROVIDER = f"{__name__}:kernels"
WHAT = "the nearest fallback's kernel"


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only C-contiguous view of ``a`` (a copy only where ``a`` is not C-contiguous)."""
    view = np.ascontiguousarray(a).view()
    view.setflags(write=False)
    return view


def kernel_arguments(targets, g, ambient, Lab_des, metric: int, index, starts, inner, iterations: int, out) -> tuple:
    """The arguments of ``kernels.nearest_kernel``, in the types of its one signature.

    targets (n, 3), g (n,), ambient (n, 3), Lab_des (n, 3) float64; metric : DELTA_E code;
    index : NearestIndex; starts : StartTable (NO_START for none); inner : InteriorIndex (NO_INTERIOR
    for none); out : (u (n, 3), XYZ (n, 3), ΔE (n,)) float64 C arrays the kernel fills.
    """
    return (
        _frozen(targets),
        _frozen(g),
        _frozen(ambient),
        _frozen(Lab_des),
        _frozen(index.XYZ_n),
        int(metric),
        tuple(_frozen(a) for a in index.grid),
        _frozen(index.XYZ),
        _frozen(index.box),
        float(index.k),
        tuple(_frozen(a) for a in index.candidates),
        _frozen(starts.voxel_start),
        tuple(_frozen(a) for a in inner.candidates),
        int(iterations),
        *out,
    )


@functools.cache
def signature(metric: str = "CIE 1976") -> tuple:
    """The numba types of :func:`kernel_arguments` for ``metric`` (a DELTA_E name), from placeholders;
    the metric's type is a literal, so that the kernel compiles that metric's code alone (model._residual)."""
    from colorstation.fallback.nearest.index import NO_INTERIOR, NearestIndex, kernel_grid
    from colorstation.fallback.nearest.start import NO_START
    from colorstation.vocabulary import DELTA_E

    nodes = np.array([0.0, 1.0])
    grid, XYZ, box = kernel_grid(SimpleNamespace(nodes=(nodes, nodes, nodes), XYZ=np.zeros((2, 2, 2, 3))))
    index = NearestIndex(grid, XYZ, box, np.ones(3), 1.0, *NO_INTERIOR.candidates[3:], *NO_INTERIOR.candidates[:3])
    rows, vectors = np.zeros(1), np.zeros((1, 3))
    out = (np.empty((1, 3)), np.empty((1, 3)), np.empty(1))
    code = DELTA_E.code(metric)
    return argument_types(kernel_arguments(vectors, rows, vectors, vectors, code, index, NO_START, NO_INTERIOR, 1, out))


def argument_types(arguments: tuple) -> tuple:
    """The numba types of the kernel's ``arguments``, the metric's a literal of its value."""
    import numba

    from colorstation.fallback.nearest.kernels import nearest_kernel

    at = list(inspect.signature(nearest_kernel.py_func).parameters).index("metric")
    types = tuple(numba.typeof(a) for a in arguments)
    return types[:at] + (numba.types.literal(arguments[at]),) + types[at + 1 :]


def kernels(metric: str = "CIE 1976") -> list[tuple]:
    """(dispatcher, signature) of what a search with ``metric`` compiles: cache.precompile's provider."""
    from colorstation.fallback.nearest.kernels import nearest_kernel

    return [(nearest_kernel, signature(metric))]


def precompile(metric: str = "CIE 1976", meanwhile: str | None = None) -> bool:
    """Have a second process compile the kernel for ``metric`` unless numba's cache holds it; True if started.

    ``meanwhile``: the provider of kernels to compile here while the search waits (cache.precompile.start).
    """
    from colorstation.cache.precompile import start

    return start(NAME, PROVIDER, {"metric": metric}, WHAT, meanwhile)


_MATCHES: dict = {}
"""(metric, :func:`_layout` of the arguments) → whether their numba types are :func:`signature`'s."""


def _layout(a):
    """What numba's type of ``a`` depends on: an array's dtype, dimensions, contiguity, flags; a
    tuple's elements; a scalar's Python type (and an int's value, as the metric is a literal)."""
    if isinstance(a, np.ndarray):
        f = a.flags
        return (a.dtype.str, a.ndim, f.c_contiguous, f.f_contiguous, f.writeable, f.aligned)
    if isinstance(a, tuple):
        return tuple(_layout(x) for x in a)
    return (type(a), a) if isinstance(a, int) else type(a)


def call_kernel(arguments: tuple, metric: str) -> None:
    """``nearest_kernel`` on ``arguments`` (from :func:`kernel_arguments`), compiled for ``metric`` alone, once
    the helper, if any, is done: numba loads what the helper compiled, or compiles it here."""
    from colorstation.cache.precompile import ready
    from colorstation.fallback.nearest.kernels import nearest_kernel

    ready(NAME)
    expected = signature(metric)
    key = (metric, _layout(arguments))
    if key not in _MATCHES:  # numba.typeof of every argument costs ~0.5 ms a call: once per layout
        _MATCHES[key] = argument_types(arguments) == expected
    if not _MATCHES[key]:  # kernel_arguments makes this so; a change it misses compiles anew
        nearest_kernel(*arguments)
        return
    _compiled(metric)(*arguments)


@functools.cache
def _compiled(metric: str):
    """The compiled function itself of :func:`signature` (the dispatcher, called with an int, would compile
    the plain-int kernel), looked up once: ``compile`` of a signature it holds still costs ~2 ms a call."""
    from colorstation.fallback.nearest.kernels import nearest_kernel

    return nearest_kernel.compile(signature(metric))
