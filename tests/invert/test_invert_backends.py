"""Every inversion backend against the numpy reference, on the same inputs."""

from __future__ import annotations

import numpy as np
import pytest

from colorstation.bench.synthetic import coherent_targets, synthetic_XYZ
from colorstation.invert import TOL, TetraLUT, forward, invert_with_tetra


def _lut(folded: bool) -> TetraLUT:
    nodes = tuple(np.linspace(0.0, 1.0, n) ** e for n, e in zip((6, 5, 7), (1.4, 1.3, 1.5)))
    XYZ = synthetic_XYZ(np.stack(np.meshgrid(*nodes, indexing="ij"), axis=-1))
    if folded:  # a noisy node pushed past its neighbour
        XYZ[2, 2, 3] = XYZ[3, 3, 4] * 1.05
    return TetraLUT.build(nodes, XYZ)


LUTS = {"smooth": _lut(False), "folded": _lut(True)}


def _inputs(tlut: TetraLUT) -> np.ndarray:
    """In-gamut (random and image-like), gamut-surface, out-of-gamut and NaN targets."""
    rng = np.random.default_rng(7)
    lo, hi = tlut.node_bounds
    c = lo + rng.random((1500, 3)) * (hi - lo)
    surface = c[:600].copy()
    axis = np.arange(600) % 3
    surface[np.arange(600), axis] = np.where(np.arange(600) % 2, hi[axis], lo[axis])
    image, _, _ = coherent_targets(tlut, 2000, out_fraction=0.3)  # incl. three out-of-gamut kinds
    nan = forward(tlut, c[:4])
    nan[0, 0], nan[1], nan[2, 2], nan[3, 1] = np.nan, np.nan, np.inf, -np.inf
    return np.concatenate([forward(tlut, c), forward(tlut, surface), image, nan])


def _run(backend: str, tlut: TetraLUT, targets: np.ndarray):
    if backend == "numba" or backend == "numpy":
        return invert_with_tetra(tlut, targets, backend), TOL.coords_float64
    from colorstation.invert.opencl_backend import OpenCLInverter, find_devices

    if not find_devices():
        pytest.skip("pyopencl finds no OpenCL device (install a driver, e.g. pocl)")
    precision = backend.split("-")[1]
    device = find_devices()[0]
    if precision == "float64" and "cl_khr_fp64" not in device.extensions:
        pytest.skip(f"OpenCL device {device.name!r} has no cl_khr_fp64")
    inv = OpenCLInverter(device, precision=precision)
    tol = TOL.coords_float64 if precision == "float64" else TOL.coords_float32
    return inv.invert(tlut, targets), tol


CASES = [
    (b, lut)
    for b in ("numpy", "numba", "opencl-float64", "opencl-float32")
    for lut in LUTS
    # in a folded LUT overlapping tetrahedra give different coordinates, and float32
    # rounding may rank two near-equal candidates the other way: float64 only there
    if not (b == "opencl-float32" and lut == "folded")
]


@pytest.mark.parametrize("backend, lut", CASES)
def test_backend_matches_reference(backend, lut):
    tlut = LUTS[lut]
    targets = _inputs(tlut)
    ref_coords, ref_tetra = invert_with_tetra(tlut, targets, "numpy")
    (coords, tetra), tol = _run(backend, tlut, targets)
    ref_found = ref_tetra >= 0
    np.testing.assert_array_equal(tetra >= 0, ref_found)
    assert ref_found[:2100].all() and not ref_found[-4:].any()  # in-gamut, surface found; NaN not
    assert (~ref_found).sum() >= 500  # the out-of-gamut share was tested
    np.testing.assert_allclose(coords[ref_found], ref_coords[ref_found], rtol=0, atol=tol)
    assert np.isnan(coords[~ref_found]).all()
    if tol == TOL.coords_float64:  # same rule, same pick
        assert (tetra == ref_tetra).mean() > 0.999
