"""A projector whose output falls off across its image: with its uniformity file the engine reproduces
colours as well as it does for a uniform projector; without it the falloff shows.

Truth: the falloff projector simulator (colorstation.simulate.falloff) and analytic plane geometry.
"""

import numpy as np
import pytest
from falloff_factory import build_falloff_scene, falloff_projector, truth_Lab

from colorstation.colorimetry import Lab_to_XYZ, XYZ_to_Lab, delta_E
from colorstation.solve.falloff_kernels import corrected_targets_kernel, corrected_targets_reference
from colorstation.solve.frame import MASK_FALLBACK, MASK_IN_GAMUT, SolveOptions
from colorstation.solve.luts import full_resolution_pixels
from colorstation.station import Station

SCALE = 0.2
SPOTS = 5  # a 5 × 5 lattice of spots, inset from the image's edges
SPOT_RADIUS = 2  # preview pixels: a spot of about 25 full-resolution pixels across


@pytest.fixture(scope="module")
def projector():
    return falloff_projector()


@pytest.fixture(scope="module")
def stations(tmp_path_factory, projector):
    make = tmp_path_factory.mktemp
    return {
        "file": Station(build_falloff_scene(make("with"), projector)),
        "none": Station(build_falloff_scene(make("without"), projector, with_file=False)),
    }


@pytest.fixture(scope="module")
def uniform(tmp_path_factory):
    """A projector without falloff, with and without a (flat) uniformity file."""
    make, model = tmp_path_factory.mktemp, falloff_projector(corner=1.0, tilt=0.0)
    return model, {
        "file": Station(build_falloff_scene(make("uniform_with"), model)),
        "none": Station(build_falloff_scene(make("uniform_without"), model, with_file=False)),
    }


def shown(station, projector, variant, mask_class, **kw):
    """Solve ``variant`` at the scene's pose; the frame, its geometry, the hits ``sel`` whose mask is
    ``mask_class``, their flat pixel indices and the true Lab (m, 3) the projector shows there."""
    geometry = station.geometry("main", None, scale=SCALE)
    frame = station.solve("main", variant, SolveOptions(**kw), geometry=geometry)
    mask = frame.mask.reshape(-1)[geometry.index]
    sel = np.flatnonzero(mask == mask_class)
    idx = geometry.index[sel]
    spec = station.scene.projectors["main"]
    pixels = full_resolution_pixels(spec, geometry.width, geometry.height, idx)
    rgb = frame.rgb.reshape(-1, 3)[idx].astype(np.float64)
    Lab = truth_Lab(
        station.scene, projector, rgb, pixels, geometry.point[sel], geometry.pose.position, geometry.material[sel]
    )
    return frame, geometry, sel, idx, Lab


def measure(station, projector, variant="sand", **kw):
    """Per in-gamut pixel ΔE*ab on the object, and ΔE*ab of the mean colour in each spot."""
    frame, geometry, sel, idx, Lab = shown(station, projector, variant, MASK_IN_GAMUT, **kw)
    desired = frame.desired_Lab.reshape(-1, 3)[idx]
    pixel_dE = delta_E(Lab, desired)
    x, y = idx % geometry.width, idx // geometry.width
    spots = []
    for cy in np.linspace(4, geometry.height - 5, SPOTS):
        for cx in np.linspace(4, geometry.width - 5, SPOTS):
            inside = (np.abs(x - cx) <= SPOT_RADIUS) & (np.abs(y - cy) <= SPOT_RADIUS)
            material = geometry.material[sel][inside]
            if inside.sum() < 5 or np.any(material != material[0]):
                continue
            XYZ_n = station.scene.white.XYZ_n
            mean = XYZ_to_Lab(Lab_to_XYZ(Lab[inside], XYZ_n).mean(axis=0), XYZ_n)
            spots.append(delta_E(mean, desired[inside][0]))
    return pixel_dE, np.array(spots), frame, geometry


def test_with_the_file_colours_are_reproduced_across_the_image(stations, projector):
    pixel, spots, _, _ = measure(stations["file"], projector)
    assert pixel.size > 20000 and spots.size >= 15
    assert spots.mean() <= 0.15 and spots.max() <= 0.6
    assert np.percentile(pixel, 99) <= 0.6


def test_with_the_file_as_well_as_a_uniform_projector(uniform, stations, projector):
    """A saturated paint, where the 3D LUT's own interpolation error dominates: the falloff adds nothing."""
    model, baseline = uniform
    u_pixel, u_spots, _, _ = measure(baseline["none"], model, "paint")
    pixel, spots, _, _ = measure(stations["file"], projector, "paint")
    assert spots.mean() <= u_spots.mean() + 0.02 and spots.max() <= u_spots.max() + 0.05
    assert np.percentile(pixel, 99) <= np.percentile(u_pixel, 99) + 0.05


def test_without_the_file_the_falloff_shows(stations, projector):
    pixel, spots, _, _ = measure(stations["none"], projector)
    assert np.percentile(pixel, 99) > 3.0 and spots.max() > 3.0


def test_a_uniform_projector_with_a_flat_file_gives_the_same_image(uniform):
    model, stations = uniform
    a = measure(stations["file"], model)[2]
    b = measure(stations["none"], model)[2]
    assert np.array_equal(a.mask, b.mask)
    assert np.nanmax(np.abs(a.rgb - b.rgb)) < 2e-3


def test_nearest_fallback_predicts_what_the_falloff_projector_shows(stations, projector):
    frame, _, sel, idx, truth = shown(stations["file"], projector, "vivid", MASK_FALLBACK, out_of_gamut="nearest")
    assert sel.size > 100
    predicted = frame.achieved_Lab.reshape(-1, 3)[idx]
    assert np.percentile(delta_E(truth, predicted), 99) < 0.3


def test_falloff_kernel_matches_its_numpy_reference(stations):
    luts = stations["file"].luts("main")
    mat = luts.material(0)
    f = mat.falloff.falloff
    rng = np.random.default_rng(3)
    u, v = rng.uniform(0, 1399, 500), rng.uniform(0, 1049, 500)
    T = rng.uniform(0.1, 30.0, (500, 3))
    args = (u, v, f.x_scale, f.y_scale, f.powers, mat.falloff.A, np.asarray(mat.XYZ[-1, -1, -1]), T)
    a_T, a_g = corrected_targets_kernel(*args)
    b_T, b_g = corrected_targets_reference(*args)
    assert np.allclose(a_T, b_T, rtol=1e-10) and np.allclose(a_g, b_g, rtol=1e-10)
    assert 0.6 < a_g.min() < 0.9 and 0.99 < a_g.max() < 1.05
