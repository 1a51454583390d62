"""Two projectors split a colour where they overlap: checked with the simulator's own physics.

The scene (two_projector_factory): an RGB-LED projector a and a UHP-lamp
projector b light one panel from either side, with a box in the overlap.
The variants are outside each projector's gamut over most of the overlap:
``vivid`` is inside the pair's gamut almost everywhere and needs splits in
which the two projectors make different hues (the paper's greedy misses
those); ``deep`` is so saturated that part of the overlap cannot be made.
"""

import json

import numpy as np
import pytest
from PIL import Image
from scipy.ndimage import binary_erosion
from two_projector_factory import (
    BOX,
    brute_force_split,
    build_two_projector_scene,
    led_and_lamp,
    panel_points,
    truth_Lab,
)

from colorstation.cli import main
from colorstation.colorimetry import delta_E, spectral_to_XYZ
from colorstation.errors import ColorstationError
from colorstation.geometry.camera import project_points
from colorstation.simulate.physics import ambient_radiance
from colorstation.solve.frame import MASK_FALLBACK, MASK_OVERLAP, SolveOptions
from colorstation.split.correspondence import partner_rows
from colorstation.split.fused import CHAIN
from colorstation.split.overlap import solve_overlapping
from colorstation.station import Station

SCALE = 0.2  # the projectors are written at 280 × 210, a preview of 1400 × 1050
VARIANTS = {
    "vivid": {"clay": "lab = [55.0, 75.0, 30.0]", "primer": "lab = [60.0, -60.0, -20.0]"},
    "deep": {"clay": "lab = [60.0, 40.0, -70.0]", "primer": "lab = [85.0, -80.0, 60.0]"},
}
NAMES = ("a", "b")


@pytest.fixture(scope="module")
def models():
    return led_and_lamp()


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory, models):
    return build_two_projector_scene(tmp_path_factory.mktemp("two"), VARIANTS, models=models, scale=SCALE)


@pytest.fixture(scope="module")
def station(scene_path):
    return Station(scene_path)


@pytest.fixture(scope="module")
def geometry(station):
    return {name: station.geometry(name) for name in NAMES}


@pytest.fixture(scope="module")
def solved(station):
    cache = {}

    def solve(variant, method="search", out_of_gamut="nearest"):
        key = (variant, method, out_of_gamut)
        if key not in cache:
            cache[key] = solve_overlapping(
                station, NAMES, variant, SolveOptions(out_of_gamut=out_of_gamut), method=method
            )
        return cache[key]

    return solve


def intrinsics(station):
    return {name: station.scene.projectors[name].intrinsics for name in NAMES}


def overlap_truth(station, models, frames, geometry, name):
    """Simulated ΔE*ab at the panel points of ``name``'s reproduced overlap pixels (mask class 3)."""
    geo, frame = geometry[name], frames[name]
    rows = panel_points(geo, np.flatnonzero(frame.mask.reshape(-1)[geo.index] == MASK_OVERLAP))
    scene = station.scene
    reflectance = np.stack([scene.materials[scene.material_names[k]].reflectance for k in geo.material[rows]])
    normals = np.tile([0.0, 0.0, 1.0], (rows.size, 1))
    Lab = truth_Lab(
        scene, models, {n: f.rgb for n, f in frames.items()}, geo.point[rows], normals, reflectance, intrinsics(station)
    )
    return delta_E(Lab, frame.desired_Lab.reshape(-1, 3)[geo.index[rows]])


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_overlap_colours_match_the_simulator(station, models, geometry, solved, variant):
    frames = solved(variant)
    for name in NAMES:
        overlap = frames[name].stats()["overlap"]
        assert overlap["gained_fraction"] > 0.3  # mostly out of this projector's own gamut
        de = overlap_truth(station, models, frames, geometry, name)
        assert de.size > 0.6 * overlap["pixels"]
        assert de.mean() <= 0.4 and de.max() <= 1.0, (name, de.mean(), de.max())


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_feasible_overlap_pixels_are_found(station, models, geometry, solved, variant):
    """≥ 99 % of the overlap pixels a brute-force search on the simulator can make are mask class 3.

    Points are drawn at random from the panel part of each projector's
    overlap; the brute force calls a point feasible when some drive pair
    makes its colour to 1e-4 of T' (ΔE* ≈ 0.01), out of reach beyond 2e-2.
    """
    scene = station.scene
    frames = {method: solved(variant, method) for method in ("search", "greedy")}
    desired = scene.desired_XYZ(variant)
    rng = np.random.default_rng(7)
    normal = np.array([[0.0, 0.0, 1.0]])
    feasible, infeasible = 0, 0
    found, claimed = {"search": 0, "greedy": 0}, 0
    for name, other, count in (("a", "b", 25), ("b", "a", 15)):
        geo = geometry[name]
        overlap = partner_rows(geo, geometry[other], intrinsics(station)[other])
        for row in rng.choice(panel_points(geo, np.flatnonzero(overlap >= 0)), count, replace=False):
            point, material = geo.point[row], scene.material_names[geo.material[row]]
            reflectance = scene.materials[material].reflectance
            ambient = spectral_to_XYZ(
                ambient_radiance(
                    scene.ambient.irradiance, scene.ambient.up, scene.ambient.floor_ratio, normal, reflectance
                )
            )[0]
            to_lens = np.stack([scene.projectors[n].pose.position - point for n in NAMES])
            d = np.linalg.norm(to_lens, axis=1)
            g = to_lens[:, 2] / d / (np.pi * d**2)
            target = desired[material] - ambient
            residual = brute_force_split(models, reflectance, g, target) / np.abs(target).max()
            is_found = {m: f[name].mask.reshape(-1)[geo.index[row]] == MASK_OVERLAP for m, f in frames.items()}
            if residual < 1e-4:
                feasible += 1
                for m in found:
                    found[m] += is_found[m]
            elif residual > 2e-2:
                infeasible += 1
                claimed += is_found["search"]
    assert feasible >= 25
    assert found["search"] >= 0.99 * feasible, (found, feasible)
    assert claimed == 0
    if variant == "vivid":
        assert found["greedy"] < 0.85 * feasible, (found, feasible)
    else:
        assert infeasible >= 3


def test_the_greedy_split_misses_what_the_search_finds(solved):
    search, greedy = solved("vivid"), solved("vivid", method="greedy")
    for name in NAMES:
        s, g = search[name].stats()["overlap"], greedy[name].stats()["overlap"]
        assert s["search_solved"] == g["search_solved"] and s["greedy_solved"] == g["greedy_solved"]
        assert g["solved"] == g["greedy_solved"] and s["solved"] == s["search_solved"]
        assert s["greedy_solved"] < 0.8 * s["search_solved"], s
        assert s["solved_fraction"] > 0.95
    assert np.sum(search["a"].mask == MASK_OVERLAP) > np.sum(greedy["a"].mask == MASK_OVERLAP)


def _assert_the_same_without_the_comparison(alone, both, own: str, other: str):
    """The frames of a split with compare=False (``alone``) and with it (``both``) for method ``own``:
    the same images and ``own``'s count, ``other``'s count only with the comparison."""
    for name in NAMES:
        assert np.allclose(alone[name].rgb, both[name].rgb, atol=1e-12)
        assert np.array_equal(alone[name].mask, both[name].mask)
        a, b = alone[name].stats()["overlap"], both[name].stats()["overlap"]
        assert a[f"{other}_solved"] is None and b[f"{other}_solved"] is not None
        assert a[f"{own}_solved"] == b[f"{own}_solved"] == a["solved"]


def test_a_split_without_the_comparison_gives_the_same_images(station, solved):
    """compare=False (the app's moving split) repairs the chosen method's split only: the same
    images and counts, the other method's count unknown."""
    alone = solve_overlapping(station, NAMES, "vivid", SolveOptions(out_of_gamut="nearest"), compare=False)
    both = solved("vivid")
    _assert_the_same_without_the_comparison(alone, both, "search", "greedy")


def test_a_greedy_split_without_the_comparison_gives_the_same_images(station):
    """compare=False with the greedy method runs no search: the same images as with the comparison."""
    options = SolveOptions(out_of_gamut="nearest")
    alone = solve_overlapping(station, NAMES, "vivid", options, method="greedy", compare=False)
    both = solve_overlapping(station, NAMES, "vivid", options, method="greedy")
    _assert_the_same_without_the_comparison(alone, both, "greedy", "search")


def _box_hides(points, eye, pad=0.0):
    """(n,) bool: the segment from each point to ``eye`` crosses the box grown by ``pad`` (slab test)."""
    lo, hi = np.array([b[0] for b in BOX]) - pad, np.array([b[1] for b in BOX]) + pad
    direction = eye - points
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - points) / direction, (hi - points) / direction
    near = np.nanmax(np.minimum(t1, t2), axis=1)
    far = np.nanmin(np.maximum(t1, t2), axis=1)
    return (near < far) & (far > 1e-6) & (near < 1.0)


@pytest.mark.parametrize("source,other", [("a", "b"), ("b", "a")])
def test_points_hidden_by_the_box_are_not_overlap(station, geometry, source, other):
    geo, geo_other = geometry[source], geometry[other]
    partner = partner_rows(geo, geo_other, intrinsics(station)[other])
    rows = panel_points(geo, np.arange(geo.index.size))
    eye = station.scene.projectors[other].pose.position
    # a pixel's footprint is ~6 mm here: leave 2 cm either side of the shadow's edge, where the
    # nearest pixel may reach just past the silhouette
    hidden = rows[_box_hides(geo.point[rows], eye, pad=-0.02)]
    assert hidden.size > 100
    assert np.all(partner[hidden] < 0)
    # the depth test is what rejects them: the other projector's pixel there hits the box, same material
    uv, _ = project_points(intrinsics(station)[other], station.scene.projectors[other].pose, geo.point[hidden])
    pixel = np.round(uv[:, 1]).astype(int) * geo_other.width + np.round(uv[:, 0]).astype(int)
    row_of = dict(zip(geo_other.index.tolist(), range(geo_other.index.size)))
    other_rows = np.array([row_of[p] for p in pixel if p in row_of])
    assert other_rows.size > 0.9 * hidden.size
    assert np.mean(geo_other.material[other_rows] == station.scene.material_names.index("primer")) > 0.9
    assert np.all(np.abs(geo_other.point[other_rows, 2]) > 1e-3)  # on the box, not the panel
    # points clear of the box and of the image border do overlap
    clear = rows[~_box_hides(geo.point[rows], eye, pad=0.02)]
    uv, _ = project_points(intrinsics(station)[other], station.scene.projectors[other].pose, geo.point[clear])
    inside = (uv[:, 0] > 2) & (uv[:, 0] < geo_other.width - 3) & (uv[:, 1] > 2) & (uv[:, 1] < geo_other.height - 3)
    assert np.mean(partner[clear[inside]] >= 0) > 0.99


def test_pixels_outside_the_overlap_are_solved_as_alone(station, geometry, solved):
    frames = solved("vivid")
    for name, other in (("a", "b"), ("b", "a")):
        alone = station.solve(name, "vivid", SolveOptions(out_of_gamut="nearest"), geometry=geometry[name])
        partner = partner_rows(geometry[name], geometry[other], intrinsics(station)[other])
        # the other projector's light reaches none of them, across a material edge neither (the border band)
        lit = partner_rows(geometry[name], geometry[other], intrinsics(station)[other], same_material=False)
        pixels = geometry[name].index[lit < 0]
        assert pixels.size > 1000
        rgb, rgb_alone = frames[name].rgb.reshape(-1, 3), alone.rgb.reshape(-1, 3)
        assert np.array_equal(rgb[pixels], rgb_alone[pixels])
        assert np.array_equal(frames[name].mask.reshape(-1)[pixels], alone.mask.reshape(-1)[pixels])
        overlap = frames[name].stats()["overlap"]
        assert overlap["pixels"] == int(np.sum(partner >= 0))
        assert overlap["border"] == int(np.sum((lit >= 0) & (partner < 0)))
        assert overlap["solved"] == int(np.sum(frames[name].mask == MASK_OVERLAP))
        assert overlap["gained"] <= overlap["solved"] and overlap["partner"] == other


def test_split_images_are_smooth_inside_the_overlap(geometry, solved):
    """Neighbouring reproduced pixels of one material get neighbouring drive values (no seams).

    Two pixels in from the overlap's edge, where pixels fill in for partners
    that keep their single-projector value.
    """
    for name in NAMES:
        geo, frame = geometry[name], solved("vivid")[name]
        material = np.full(geo.size, -1)
        material[geo.index] = geo.material
        material = material.reshape(frame.mask.shape)
        ok = binary_erosion(frame.mask == MASK_OVERLAP, iterations=2)
        pair = ok[:, 1:] & ok[:, :-1] & (material[:, 1:] == material[:, :-1])
        step = np.abs(np.diff(frame.rgb, axis=1)).max(axis=2)[pair]
        assert pair.sum() > 10000
        assert np.median(step) < 0.005 and np.percentile(step, 99) < 0.025 and step.max() < 0.15, (
            name,
            np.percentile(step, 99),
            step.max(),
        )


def test_unreproducible_colours_follow_out_of_gamut(solved):
    black, nearest = solved("deep", out_of_gamut="black"), solved("deep")
    for name in NAMES:
        bad = black[name].mask == MASK_FALLBACK
        assert bad.sum() > 100
        # a pixel's class also depends on its partner's value: next to a black fallback pixel a split
        # that the nearest colour would have completed fails too
        bad_nearest = nearest[name].mask == MASK_FALLBACK
        assert np.mean(bad[bad_nearest]) > 0.99 and bad.sum() < 1.2 * bad_nearest.sum(), (bad.sum(), bad_nearest.sum())
        assert np.mean(np.all(black[name].rgb[bad] == 0, axis=1)) > 0.95
        assert np.nanmean(nearest[name].delta_E[bad]) < np.nanmean(black[name].delta_E[bad])
        assert np.all(nearest[name].delta_E[nearest[name].mask == MASK_OVERLAP] <= 0.5)


def test_split_needs_two_projectors_and_the_lut_method(station):
    with pytest.raises(ColorstationError):
        solve_overlapping(station, ["a"], "vivid")
    with pytest.raises(ColorstationError):
        solve_overlapping(station, ["a", "a"], "vivid")
    with pytest.raises(ColorstationError):
        solve_overlapping(station, NAMES, "vivid", SolveOptions(method="matrix"))


def test_cli_writes_both_images_with_the_overlap_class(scene_path, station, tmp_path, monkeypatch):
    # the command builds its Station from the path; hand it the one already built (its LUTs)
    import colorstation.station

    monkeypatch.setattr(colorstation.station, "Station", lambda path, **options: station)
    out = tmp_path / "out"
    assert (
        main(
            [
                "compensate",
                str(scene_path),
                "--variant",
                "vivid",
                "--projector",
                "a",
                "--projector",
                "b",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    stats = json.loads((out / "stats.json").read_text())
    for name, other in (("a", "b"), ("b", "a")):
        rgb = np.load(out / f"{name}.rgb.npy")
        mask = np.asarray(Image.open(out / f"{name}.mask.png"))
        assert rgb.shape == (210, 280, 3) and mask.shape == (210, 280)
        assert np.sum(mask == MASK_OVERLAP) > 10000
        overlap = stats["projectors"][name]["overlap"]
        assert overlap["partner"] == other and overlap["solved"] == int(np.sum(mask == MASK_OVERLAP))


def test_the_bundled_two_projector_demo_overlaps_and_splits():
    from pathlib import Path

    scene = Path(__file__).resolve().parents[2] / "measurements" / "demo" / "two_projectors.toml"
    demo = Station(scene)
    assert list(demo.scene.projectors) == ["main", "rear"]
    frames = solve_overlapping(demo, ("main", "rear"), "graphite", SolveOptions(out_of_gamut="nearest"), scale=0.1)
    for name, frame in frames.items():
        overlap = frame.overlap
        assert overlap["pixels"] > 0.3 * frame.stats()["on_object"], name  # the rear half of the door
        assert np.sum(frame.mask == MASK_OVERLAP) == overlap["solved"] > 0.9 * overlap["pixels"], name
    # main lights the front of the door alone: there it is solved as a single projector
    assert np.sum(frames["main"].mask == 1) > 0


def test_given_geometries_are_used_and_a_cancelled_split_stops(station, geometry, solved):
    from colorstation.errors import SolveCancelled

    calls = []

    class Counting:
        """The station, counting its ray casts."""

        def __getattr__(self, name):
            return getattr(station, name)

        def geometry(self, *args, **kwargs):
            calls.append(args)
            return station.geometry(*args, **kwargs)

    frames = solve_overlapping(Counting(), NAMES, "vivid", SolveOptions(out_of_gamut="nearest"), geometries=geometry)
    assert calls == []
    reference = solved("vivid")
    for name in NAMES:
        assert np.array_equal(frames[name].mask, reference[name].mask)
    asked = []

    def cancel_second_time():
        asked.append(1)
        return len(asked) >= 2

    with pytest.raises(SolveCancelled):
        solve_overlapping(
            station,
            NAMES,
            "vivid",
            SolveOptions(out_of_gamut="nearest"),
            geometries=geometry,
            cancelled=cancel_second_time,
        )
    assert len(asked) == 2


def test_blocks_change_no_result_and_each_block_asks_whether_to_stop(station, geometry, solved, monkeypatch):
    import colorstation.split.points as split_points

    def split(block):
        monkeypatch.setattr(split_points, "BLOCK", block)
        asked = []
        frames = solve_overlapping(
            station,
            NAMES,
            "vivid",
            SolveOptions(out_of_gamut="nearest"),
            geometries=geometry,
            cancelled=lambda: asked.append(1) is None and False,
        )
        return frames, len(asked)

    small, asked_small = split(6 * CHAIN)  # the search's chains are not cut
    whole, asked_whole = split(1 << 30)
    reference = solved("vivid")
    for frames in (small, whole):
        for name in NAMES:
            assert np.array_equal(frames[name].mask, reference[name].mask), name
            assert np.allclose(frames[name].rgb, reference[name].rgb, atol=1e-12, rtol=0, equal_nan=True), name
    assert small[NAMES[0]].overlap["pixels"] > 4 * 6 * CHAIN
    assert asked_small > asked_whole + 4  # every block of the leader's split asks once more
