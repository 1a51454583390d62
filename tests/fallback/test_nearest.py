"""Nearest-ΔE* fallback (eq. 14): accuracy against the brute-force optimum, backends against
their references, the model against colour-science and invert.forward, edge cases."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest

from colorstation.bench.nearest import D65_WHITE, bench_nearest, frame_pixels, random_pixels, synthetic_tetra
from colorstation.colorimetry import XYZ_to_Lab, delta_E, spectral_to_XYZ
from colorstation.errors import ColorstationError
from colorstation.fallback.dispatch import PixelContext, apply_fallback
from colorstation.fallback.nearest import kernels as gamut_kernels
from colorstation.fallback.nearest import reference as gamut_numpy
from colorstation.fallback.nearest.index import boundary_samples, kernel_grid, nearest_index
from colorstation.fallback.nearest.lab import residual_CIE2000, residual_CIE2000_numpy
from colorstation.fallback.nearest.scan import spread_kernel
from colorstation.fallback.nearest.search import brute_force_nearest, nearest, nearest_with_delta_E
from colorstation.invert.forward import forward
from colorstation.invert.tetra import TetraLUT
from colorstation.lut.linearize import ToneCurves
from colorstation.simulate.projector import ProjectorModel


@pytest.fixture(scope="module")
def tetra():
    return synthetic_tetra()


def _context(pixels, rows=slice(None), metric=None):
    return PixelContext(
        pixels.g[rows], pixels.ambient[rows], pixels.desired_Lab[rows], pixels.XYZ_n, metric or pixels.metric
    )


def _on_object_delta_E(tetra, u, ctx):
    Lab = XYZ_to_Lab(ctx.g[:, None] * forward(tetra, u) + ctx.ambient, ctx.XYZ_n)
    return delta_E(Lab, ctx.desired_Lab, ctx.metric)


def _forward_numba(grid, XYZ, U):
    """F (n, 3) and dF/du (n, 3, 3) from the kernels' own compiled functions."""
    F, J = zip(*(gamut_kernels.forward_at(tuple(u), grid, XYZ) for u in U))
    return np.array(F), np.swapaxes(np.array(J), 1, 2)


def test_within_0_3_of_brute_force_for_99_percent(tetra):
    """The acceptance criterion on 2000 pixels of varied g, ambient and desired colour (ΔE*ab)."""
    targets, pixels = random_pixels(tetra, 2000, seed=11)
    ctx = _context(pixels)
    u, _, de = nearest_with_delta_E(tetra, targets, ctx)
    _, de_ref = brute_force_nearest(tetra, ctx, samples_per_cell=4)
    excess = de - de_ref
    assert np.mean(excess <= 0.3) >= 0.99
    assert np.percentile(excess, 95) < 0.01
    assert np.allclose(de, _on_object_delta_E(tetra, u, ctx), atol=1e-9)  # reported ΔE is the true one
    assert np.all(u >= 0) and np.all(u <= 1)


def test_within_0_3_on_the_simulated_projector():
    """The same criterion on the project's own DLP physics (simulate.ProjectorModel), linearised."""
    drive = np.linspace(0.0, 1.0, 12)
    grid = np.stack(np.meshgrid(drive, drive, drive, indexing="ij"), -1).reshape(-1, 3)
    XYZ = spectral_to_XYZ(ProjectorModel.default().lens_radiance(grid)).reshape(12, 12, 12, 3)
    XYZ *= 500.0 / XYZ[-1, -1, -1, 1]
    lut = TetraLUT.build(ToneCurves.from_lut_Y((drive,) * 3, XYZ[..., 1]).u_nodes, XYZ)
    targets, pixels = random_pixels(lut, 800, seed=23)
    _, _, de = nearest_with_delta_E(lut, targets, _context(pixels))
    _, de_ref = brute_force_nearest(lut, _context(pixels), samples_per_cell=3)
    assert np.mean(de - de_ref <= 0.3) >= 0.99


def test_nearest_CIE2000_just_outside_the_gamut(tetra):
    """ΔE00 for colours pushed just out of gamut (odd rows of random_pixels): at the optimum."""
    targets, pixels = random_pixels(tetra, 600, seed=12, metric="CIE 2000")
    near = np.arange(1, 600, 2)
    ctx = _context(pixels, near)
    u, _, de = nearest_with_delta_E(tetra, targets[near], ctx)
    _, de_ref = brute_force_nearest(tetra, ctx, samples_per_cell=3)
    assert np.mean(de - de_ref <= 0.3) >= 0.99
    assert np.allclose(de, _on_object_delta_E(tetra, u, ctx), atol=1e-8)
    u76, _ = nearest(tetra, targets[near], _context(pixels, near, "CIE 1976"))
    assert np.all(de <= _on_object_delta_E(tetra, u76, ctx) + 0.01)  # it optimises ΔE00, not ΔE*ab


@pytest.mark.parametrize("metric", ["CIE 1976", "CIE 2000"])
def test_numba_matches_the_brute_force_reference(tetra, metric):
    """The "numpy" kernels are the independent brute force: the search reaches its optimum (or better)."""
    targets, pixels = random_pixels(tetra, 60, seed=13, metric=metric)
    ctx = _context(pixels)
    u_nb, XYZ_nb, de_nb = nearest_with_delta_E(tetra, targets, ctx, backend="numba")
    u_np, XYZ_np, de_np = nearest_with_delta_E(tetra, targets, ctx, backend="numpy")
    assert np.mean(de_nb - de_np <= 0.3) >= 0.95  # 60 pixels; the 99 % figure is checked on 2,000 below
    assert np.median(de_nb - de_np) <= 0.01
    assert np.allclose(de_np, _on_object_delta_E(tetra, u_np, ctx), atol=1e-8)
    assert np.allclose(XYZ_nb, forward(tetra, u_nb), rtol=1e-12, atol=1e-12)
    assert np.allclose(XYZ_np, forward(tetra, u_np), rtol=1e-12, atol=1e-12)


def test_frame_pixels_follow_their_neighbours(tetra):
    """Coherent pixels (warm starts from the previous optimum) still reach the brute-force optimum."""
    targets, pixels = frame_pixels(tetra, 14000, seed=22)
    targets, ctx = targets[:1500], _context(pixels, slice(0, 1500))
    ctx.g[700] = np.nan  # a gap inside a block
    u_nb, XYZ_nb, de_nb = nearest_with_delta_E(tetra, targets, ctx, backend="numba")
    assert np.isnan(de_nb[700])
    ok = np.isfinite(de_nb)
    rows = np.flatnonzero(ok)[::5]
    _, de_ref = brute_force_nearest(tetra, _context(pixels, rows), samples_per_cell=3)
    assert np.mean(de_nb[rows] - de_ref <= 0.3) >= 0.99


@pytest.mark.parametrize("metric", ["CIE 1976", "CIE 2000"])
def test_brute_force_kernel_matches_colour_science_reference(tetra, metric):
    """The numpy brute force scores with colour-science's Lab and ΔE: same optimum as the kernel."""
    _, pixels = random_pixels(tetra, 6, seed=14, metric=metric)
    ctx = _context(pixels)
    u_nb, de_nb = brute_force_nearest(tetra, ctx, samples_per_cell=2, backend="numba")
    u_np, de_np = brute_force_nearest(tetra, ctx, samples_per_cell=2, backend="numpy")
    assert np.allclose(de_nb, de_np, atol=1e-9)
    assert np.allclose(u_nb, u_np, atol=1e-9)


def test_in_gamut_target_gets_its_exact_inversion(tetra):
    rng = np.random.default_rng(15)
    u_true = rng.uniform(0.05, 0.95, (200, 3))
    g = rng.uniform(0.05, 0.3, 200)
    ambient = rng.uniform(0, 10, (200, 3))
    target = forward(tetra, u_true)
    ctx = PixelContext(g, ambient, XYZ_to_Lab(g[:, None] * target + ambient, D65_WHITE), D65_WHITE)
    u, XYZ = nearest(tetra, target, ctx)
    assert np.allclose(XYZ, target, rtol=1e-5, atol=1e-5 * target.max())
    assert np.max(_on_object_delta_E(tetra, u, ctx)) < 1e-3  # invisible; Gauss-Newton stops there


def test_forward_matches_invert_forward_with_its_jacobian(tetra):
    grid, XYZ, _ = kernel_grid(tetra)
    rng = np.random.default_rng(16)
    nodes = tetra.nodes[0]
    U = np.concatenate(
        [
            rng.random((500, 3)),
            boundary_samples(tetra.nodes, 1)[:200],
            rng.choice(nodes, (100, 3)),
            [[np.nan, 0.5, 0.5], [-0.5, 1.5, 0.2]],
        ]
    )
    F_nb, J_nb = _forward_numba(grid, XYZ, U)
    F_np, J_np, _ = gamut_numpy.forward_jacobian(grid, XYZ, U)
    expected = forward(tetra, np.clip(np.nan_to_num(U, nan=0.0), 0, 1))
    assert np.allclose(F_nb, expected, rtol=1e-12, atol=1e-12)
    assert np.allclose(F_np, expected, rtol=1e-12, atol=1e-12)
    assert np.allclose(J_nb, J_np, rtol=1e-12, atol=1e-12)
    inside = rng.uniform(0.1, 0.9, (200, 3))  # Jacobian against differences
    _, J, _ = gamut_numpy.forward_jacobian(grid, XYZ, inside)
    h = 1e-7
    for a in range(3):
        step = np.zeros(3)
        step[a] = h
        diff = (forward(tetra, inside + step) - forward(tetra, inside)) / h
        same = np.all(gamut_numpy.forward_jacobian(grid, XYZ, inside + step)[1] == J, axis=(1, 2))
        assert np.allclose(diff[same], J[same, :, a], rtol=1e-5, atol=1e-6)


def test_CIE2000_residual_norm_is_delta_E00():
    rng = np.random.default_rng(17)
    a = np.stack([rng.uniform(0, 100, 3000), rng.uniform(-120, 120, 3000), rng.uniform(-120, 120, 3000)], 1)
    b = a + rng.normal(size=a.shape) * rng.uniform(0, 40, (3000, 1))
    a[:30, 1:] = 0.0  # achromatic: hue 0 by rule
    b[30:60] = a[30:60] * [1, -1, -1]  # opposite hues (h wrap)
    expected = delta_E(a, b, "CIE 2000")
    assert np.allclose(np.linalg.norm(residual_CIE2000_numpy(a, b), axis=1), expected, atol=1e-10)
    scalar = np.array([residual_CIE2000(tuple(x), tuple(y)) for x, y in zip(a[:200], b[:200])])
    assert np.allclose(np.linalg.norm(scalar, axis=1), expected[:200], atol=1e-10)


def test_unusable_pixels_and_empty_input(tetra):
    targets, pixels = random_pixels(tetra, 5, seed=18)
    pixels.g[0], pixels.g[1] = np.nan, 0.0
    pixels.desired_Lab[2, 0] = np.nan
    pixels.ambient[3, 1] = np.inf
    for backend in ("numba", "numpy"):
        u, XYZ = nearest(tetra, targets, _context(pixels), backend)
        assert np.all(np.isnan(u[:4])) and np.all(np.isnan(XYZ[:4]))
        assert np.all(np.isfinite(u[4]))
    u, XYZ = nearest(tetra, np.zeros((0, 3)), PixelContext(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), D65_WHITE))
    assert u.shape == (0, 3) and XYZ.shape == (0, 3)


def test_bad_arguments_raise(tetra):
    targets, pixels = random_pixels(tetra, 4, seed=19)
    with pytest.raises(ColorstationError, match="backend"):
        nearest(tetra, targets, _context(pixels), backend="opencl")
    with pytest.raises(ColorstationError, match="metric"):
        nearest(tetra, targets, _context(pixels, metric="CIE 1994"))
    with pytest.raises(ColorstationError, match="shape"):
        nearest(tetra, targets[:, :2], _context(pixels))
    with pytest.raises(ColorstationError, match="context"):
        nearest(tetra, targets[:3], _context(pixels))


def test_fallback_dispatch_returns_forward_of_u(tetra):
    targets, pixels = random_pixels(tetra, 50, seed=20)
    u, XYZ = apply_fallback("nearest", tetra, targets, _context(pixels))
    assert np.allclose(XYZ, forward(tetra, u))


def test_index_is_built_once_per_lut_and_white(tetra):
    first = nearest_index(tetra, D65_WHITE)
    assert nearest_index(tetra, D65_WHITE.copy()) is first
    assert nearest_index(tetra, D65_WHITE * 2) is not first
    other = synthetic_tetra(nodes=np.linspace(0.0, 1.0, 5))
    nearest_index(other, D65_WHITE)
    alive = weakref.ref(other)
    del other
    gc.collect()
    assert alive() is None  # the cache does not keep the LUT


def test_spread_kernel_matches_numpy_reference(tetra):
    index = nearest_index(tetra, D65_WHITE)
    rng = np.random.default_rng(21)
    points = XYZ_to_Lab(index.k * index.sample_XYZ, D65_WHITE)
    centres = points[rng.integers(0, len(points), 300)] + rng.normal(0, 20, (300, 3))
    coarse = np.arange(0, len(points), 7)
    d = np.linalg.norm(centres[:, None] - points[None], axis=2)
    nearest_ = np.argsort(d, axis=1)[:, :2]
    distance = np.take_along_axis(d, nearest_, axis=1)
    out_nb, out_np = np.empty((300, 5), np.int32), np.empty((300, 5), np.int32)
    spread_kernel(centres, points, np.array(index.sample_u), coarse, nearest_, distance, 0.05, 2.0, out_nb)
    gamut_numpy.spread_numpy(centres, points, index.sample_u, coarse, nearest_, distance, 0.05, 2.0, out_np)
    assert np.array_equal(out_nb, out_np)


def test_bench_nearest_reports_speed_and_accuracy():
    result = bench_nearest(2800, reference=50)
    frame, random = result["cases"]["frame"], result["cases"]["random"]
    assert 0 < frame["pixels"] <= 2800 and random["pixels"] == 2800
    assert frame["reference_pixels"] == random["reference_pixels"] == 50
    assert result["mpx_per_s"] == frame["mpx_per_s"] > 0 and random["mpx_per_s"] > 0
    assert result["within_0_3"] >= 0.95
    assert result["paper_kdtree_points"] > 300_000  # about the paper's 256·256·6
    for case in (frame, random):
        assert case["paper_kdtree_mpx_per_s"] > 0 and case["ratio_vs_paper_kdtree"] > 0
        assert 0.0 <= case["paper_kdtree_within_0_3"] <= case["within_0_3"]  # why eq. 14 is solved, not looked up


@pytest.mark.parametrize("n", [0, 1, 7])
def test_black_fallback_is_the_luts_black_at_every_pixel(n):
    tetra = synthetic_tetra()
    u, XYZ = apply_fallback("black", tetra, np.ones((n, 3)), None)
    assert u.shape == XYZ.shape == (n, 3) and not u.any()
    assert np.allclose(XYZ, forward(tetra, np.zeros((n, 3))), rtol=0, atol=1e-12)
