"""End to end on a 5³ LUT: the fitted model makes it as good as a dense grid (issue 16)."""

import json

import numpy as np
import pytest
from scene_factory import build_scene, truth_Lab

from colorstation.cli import main
from colorstation.colorimetry import delta_E
from colorstation.poses import look_at
from colorstation.simulate.projector import ProjectorModel
from colorstation.solve.frame import MASK_IN_GAMUT, SolveOptions
from colorstation.station import Station

SCALE = 0.1  # 140×105 pixels a pose: the physics is the same, the suite stays fast
POSES = [
    look_at((0.0, -0.3, 1.6), (0.0, 0.0, 0.0), up=(0, 1, 0)),
    look_at((0.5, -0.6, 1.3), (0.1, 0.1, 0.0), up=(0, 1, 0)),
    look_at((-0.6, 0.3, 1.9), (-0.1, 0.0, 0.0), up=(0, 1, 0)),
    look_at((0.2, 0.5, 1.1), (0.0, -0.1, 0.0), up=(0, 1, 0)),
    look_at((-0.3, -0.5, 1.4), (0.0, 0.1, 0.0), up=(0, 1, 0)),
    look_at((0.4, 0.2, 2.0), (0.0, 0.0, 0.0), up=(0, 1, 0)),
]
MODELS = {"lamp": lambda: ProjectorModel.default(), "led": lambda: ProjectorModel.random(np.random.default_rng(2))}


def accuracy(station, model, poses=POSES, variant="sand"):
    """Per-material spot means (m,) and all pixel ΔE*ab over POSES, in-gamut pixels only."""
    spots, pixels = [], []
    for pose in poses:
        geometry = station.geometry("main", pose, scale=SCALE)
        frame = station.solve("main", variant, SolveOptions(), geometry=geometry)
        sel = np.flatnonzero(frame.mask.reshape(-1)[geometry.index] == MASK_IN_GAMUT)
        de = delta_E(
            truth_Lab(station, model, frame, geometry, sel), frame.desired_Lab.reshape(-1, 3)[geometry.index[sel]]
        )
        material = geometry.material[sel]
        spots += [de[material == k].mean() for k in np.unique(material)]
        pixels.append(de)
    return np.array(spots), np.concatenate(pixels)


@pytest.fixture(scope="module")
def lamp(tmp_path_factory):
    model = MODELS["lamp"]()
    return build_scene(tmp_path_factory.mktemp("sparse_lamp"), model=model, grid=5), model


def test_5_cubed_reaches_the_dense_grid_accuracy_over_6_poses(lamp):
    scene, model = lamp
    station = Station(scene)
    assert station.luts("main").lut_fit.fitted and station.luts("main").lut.shape == (17, 17, 17)
    spots, pixels = accuracy(station, model)
    assert pixels.size > 1000
    assert spots.mean() <= 0.2 and spots.max() <= 0.6 and np.percentile(pixels, 99) <= 0.6


def test_an_led_projector_whose_primaries_drift_with_drive(tmp_path):
    model = MODELS["led"]()
    station = Station(build_scene(tmp_path, model=model, grid=5))
    spots, pixels = accuracy(station, model, POSES[::2])
    assert spots.mean() <= 0.2 and spots.max() <= 0.6 and np.percentile(pixels, 99) <= 0.6


def test_without_the_model_5_cubed_misses_the_goal(lamp):
    scene, model = lamp
    spots, pixels = accuracy(Station(scene, lut_model="off"), model, POSES[:2])
    assert spots.mean() > 0.3 and np.percentile(pixels, 99) > 0.6


def test_compensate_reports_the_fit_in_stats_json(lamp, tmp_path):
    scene, _ = lamp
    assert main(["compensate", str(scene), "--variant", "sand", "--out", str(tmp_path / "fit")]) == 0
    report = json.loads((tmp_path / "fit" / "stats.json").read_text())["projectors"]["main"]["lut_model"]
    assert report["fitted"] and report["grid"] == [5, 5, 5] and report["dense"] == [17, 17, 17]
    assert report["residual_max"] < 0.01 and report["leave_out_max"] < 0.6
    off = Station(scene, lut_model="off").luts("main").lut_fit.to_dict()
    assert not off["fitted"] and off["grid"] == [5, 5, 5] and off["residual_mean"] is None
