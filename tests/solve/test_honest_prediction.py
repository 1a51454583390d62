"""What the station predicts is what the object shows, for every method; eq. 6 aims every
projector at the same L'*.

The truth is the simulator's (colorstation.simulate) physics on the plane,
through :func:`test_pipeline.truth_Lab`, not the engine's transport code.
"""

import numpy as np
import pytest
from test_pipeline import POSES, solve, truth_Lab
from two_projector_factory import build_two_projector_scene

from colorstation.colorimetry import XYZ_to_Lab, delta_E
from colorstation.simulate.projector import ProjectorModel
from colorstation.solve.frame import MASK_FALLBACK, MASK_IN_GAMUT, SolveOptions
from colorstation.solve.lightness import material_areas, mean_lightness
from colorstation.station import Station


def predicted_and_true(station, model, pose, **kw):
    frame, geometry = solve(station, pose, **kw)
    rows = np.arange(geometry.index.size)
    true = delta_E(truth_Lab(station, model, frame, geometry, rows), frame.desired_Lab.reshape(-1, 3)[geometry.index])
    return frame, frame.delta_E.reshape(-1)[geometry.index], true


@pytest.mark.parametrize("method", ["lut", "matrix", "none"])
@pytest.mark.parametrize("out_of_gamut", ["black", "clip"])
def test_every_pixel_is_predicted_from_the_drive_sent(station, model, method, out_of_gamut):
    frame, predicted, true = predicted_and_true(station, model, POSES[1], method=method, out_of_gamut=out_of_gamut)
    assert np.all(np.isfinite(predicted))
    assert abs(predicted.mean() - true.mean()) <= 0.2 * true.mean() + 0.2
    assert np.percentile(np.abs(predicted - true), 99) < 0.5
    if method != "lut":
        assert true.mean() > 2.0 and predicted.mean() > 2.0  # an uncompensated frame is not "exact"


@pytest.mark.parametrize("method", ["matrix", "none"])
def test_baseline_stats_do_not_call_missed_pixels_in_gamut(station, model, method):
    frame, predicted, _ = predicted_and_true(station, model, POSES[2], method=method, out_of_gamut="clip")
    stats = frame.stats()
    in_gamut = frame.mask == MASK_IN_GAMUT
    assert np.all(frame.delta_E[in_gamut] <= 0.5)
    assert np.all(frame.mask[frame.delta_E > 0.5] == MASK_FALLBACK)
    assert stats["in_gamut_fraction"] < 0.5
    assert stats["delta_E"]["mean"] == pytest.approx(float(predicted.mean()), rel=1e-5)
    assert stats["delta_E"]["max"] >= stats["delta_E"]["p95"] >= 0.5


def test_lut_in_gamut_pixels_stay_exact(station, model):
    frame, predicted, true = predicted_and_true(station, model, POSES[0], variant="vivid", out_of_gamut="clip")
    in_gamut = frame.mask.reshape(-1)[station.geometry("main", POSES[0], 0.2).index] == MASK_IN_GAMUT
    assert in_gamut.any() and (~in_gamut).any()
    assert np.all(predicted[in_gamut] == 0)
    assert np.all(predicted[~in_gamut] > 0)
    assert true[in_gamut].mean() < 0.5  # LUT interpolation near the gamut surface


def test_eq6_mean_is_the_area_weighted_desired_lightness(station):
    scene = station.scene
    areas = material_areas(scene)
    assert areas.sum() == pytest.approx(4.0, rel=1e-9)  # the 2 m × 2 m panel
    assert areas[0] == pytest.approx(2.0, rel=1e-9)  # halves at x = 0
    L = [XYZ_to_Lab(scene.desired_XYZ("sand")[m], scene.white.XYZ_n)[0] for m in scene.material_names]
    assert mean_lightness(scene, "sand") == pytest.approx(np.dot(areas, L) / areas.sum(), abs=1e-9)


def desired_L(frame, material_pixels):
    return frame.desired_Lab.reshape(-1, 3)[material_pixels, 0]


def test_eq6_target_does_not_depend_on_the_pose(station):
    options = dict(lightness_scale=0.6, lightness_offset=-3.0)
    targets = []
    for pose in POSES:
        frame, geometry = solve(station, pose, **options)
        per_material = []
        for k in (0, 1):
            L = desired_L(frame, geometry.index[geometry.material == k])
            assert L.size and np.ptp(L) < 1e-3
            per_material.append(float(L[0]))
        targets.append(per_material)
    targets = np.array(targets)
    assert np.ptp(targets, axis=0).max() < 1e-3
    mean = mean_lightness(station.scene, "sand")
    L = [XYZ_to_Lab(station.scene.desired_XYZ("sand")[m], station.scene.white.XYZ_n)[0] for m in ("clay", "primer")]
    assert targets[0] == pytest.approx([(x - mean) * 0.6 + mean - 3.0 for x in L], abs=1e-3)


def test_eq6_both_projectors_of_a_split_aim_at_the_same_lightness(tmp_path):
    variants = {"sand": {"clay": "lab = [55.0, 6.0, 18.0]", "primer": "lab = [70.0, -4.0, 8.0]"}}
    station = Station(build_two_projector_scene(tmp_path, variants, box=False, scale=0.1))
    from colorstation.split.overlap import solve_overlapping

    options = SolveOptions(lightness_scale=0.5, lightness_offset=2.0)
    frames = solve_overlapping(station, ["a", "b"], "sand", options)
    for k in (0, 1):
        per_projector = []
        for name, frame in frames.items():
            geometry = station.geometry(name)
            L = desired_L(frame, geometry.index[geometry.material == k])
            assert L.size and np.ptp(L) < 1e-3
            per_projector.append(L[0])
        assert per_projector[0] == pytest.approx(per_projector[1], abs=1e-3)


@pytest.mark.parametrize("method", ["matrix", "none"])
def test_two_projectors_without_a_split_predict_both_lights(tmp_path, method):
    from two_projector_factory import truth_Lab as two_truth_Lab

    from colorstation.cli.compensate import solve_projectors
    from colorstation.geometry.camera import project_points

    variants = {"sand": {"clay": "lab = [55.0, 6.0, 18.0]", "primer": "lab = [60.0, -4.0, 8.0]"}}
    station = Station(build_two_projector_scene(tmp_path, variants, box=False, scale=0.1))
    scene = station.scene
    frames = solve_projectors(station, ["a", "b"], "sand", SolveOptions(method=method, out_of_gamut="clip"), {})
    models = {"a": ProjectorModel.default(), "b": ProjectorModel.default()}
    intr = {n: scene.projectors[n].intrinsics for n in ("a", "b")}
    geometry = station.geometry("a")
    uv, _ = project_points(intr["b"], scene.projectors["b"].pose, geometry.point)
    inside = (uv[:, 0] > 0) & (uv[:, 0] < intr["b"].width - 1) & (uv[:, 1] > 0) & (uv[:, 1] < intr["b"].height - 1)
    rows = np.flatnonzero(inside)
    assert rows.size > 50
    refl = np.stack([scene.materials[scene.material_names[k]].reflectance for k in geometry.material[rows]])
    images = {n: f.rgb for n, f in frames.items()}
    normals = np.tile([0.0, 0.0, 1.0], (rows.size, 1))
    Lab = two_truth_Lab(scene, models, images, geometry.point[rows], normals, refl, intr)
    frame = frames["a"]
    pixels = geometry.index[rows]
    true = delta_E(Lab, frame.desired_Lab.reshape(-1, 3)[pixels])
    predicted = frame.delta_E.reshape(-1)[pixels]
    assert abs(predicted.mean() - true.mean()) <= 0.2 * true.mean() + 0.2
    assert np.median(np.abs(predicted - true)) < 0.5
    assert any("overlap" in w for w in frame.warnings)
