"""`measure uniformity --wall-pose`: spot geometry on a registered (tilted) wall, and the session on it."""

import json

import numpy as np
import pytest
from falloff_factory import PIXEL_P
from scene_factory import INTRINSICS, RESOLUTION, build_scene, default_pose

from colorstation.cli import main
from colorstation.errors import MeasurementError
from colorstation.geometry.camera import Intrinsics
from colorstation.io.uniformity import load_uniformity
from colorstation.lut.uniformity import fit_falloff
from colorstation.measure.uniformity_plan import registered_wall_geometry, wall_geometry
from colorstation.poses import Pose
from colorstation.spectra import WAVELENGTHS

INTR = Intrinsics(*RESOLUTION, **INTRINSICS)
IDENTITY = Pose(np.eye(3), np.zeros(3))


def tilted(theta_deg: float, distance: float, projector: Pose = IDENTITY) -> Pose:
    """A wall ``distance`` ahead of ``projector`` on its axis, turned by θ about the projector's y axis."""
    t = np.radians(theta_deg)
    local = np.array([[np.cos(t), 0.0, np.sin(t)], [0.0, 1.0, 0.0], [-np.sin(t), 0.0, np.cos(t)]])
    R = projector.rotation @ local
    return Pose(R, projector.position + distance * projector.rotation[:, 2])


def test_tilted_wall_geometry_matches_a_hand_computation():
    cx, cy, f = INTRINSICS["cx"], INTRINSICS["cy"], INTRINSICS["fx"]
    u = 1300.0
    d, cos = registered_wall_geometry(INTR, IDENTITY, tilted(30, 2.0), np.array([[cx, cy], [u, cy]]))
    # centre ray (0, 0, 1) meets the plane n·X = 2 cos 30° (n = (sin 30°, 0, cos 30°)) at 2, incidence cos 30°
    assert d[0] == pytest.approx(2.0) and cos[0] == pytest.approx(np.cos(np.radians(30)))
    x = (u - cx) / f
    s, c = np.sin(np.radians(30)), np.cos(np.radians(30))
    assert cos[1] == pytest.approx((x * s + c) / np.sqrt(1 + x * x))
    assert d[1] == pytest.approx(2.0 * c * np.sqrt(1 + x * x) / (x * s + c))
    # the normal's sign does not matter; a wall facing the projector anywhere in the world is the default wall
    flipped = Pose(tilted(30, 2.0).rotation @ np.diag([1.0, -1.0, -1.0]), tilted(30, 2.0).position)
    assert np.allclose(registered_wall_geometry(INTR, IDENTITY, flipped, np.array([[u, cy]])), (d[1:], cos[1:]))
    pose = default_pose()
    pixels = np.array([[0.0, 0.0], [cx, cy], [1399.0, 1049.0]])
    got = registered_wall_geometry(INTR, pose, tilted(0, 2.5, pose), pixels)
    assert np.allclose(got, wall_geometry(INTR, pixels, 2.5))


def test_walls_that_are_missed_or_grazed_are_refused_naming_the_pixel():
    behind = Pose(np.eye(3), np.array([0.0, 0.0, -1.0]))
    with pytest.raises(MeasurementError, match=r"misses the wall") as err:
        registered_wall_geometry(INTR, IDENTITY, behind, np.array([[0.0, 0.0]]), file="wall.json")
    assert "wall.json" in str(err.value) and "--wall-pose" in str(err.value)
    with pytest.raises(MeasurementError, match=r"pixel \(1399, 0\) meets the wall at 7\d\.\d° incidence"):
        registered_wall_geometry(INTR, IDENTITY, tilted(-55, 2.0), np.array([[699.5, 0.0], [1399.0, 0.0]]))


def _session(scene, session, *extra):
    argv = ["measure", "uniformity", "--scene", str(scene), "--lattice", "3x3", "--simulate"]
    return main(argv + ["--session", str(session), "--quiet", *extra])


def test_session_on_a_tilted_wall_gives_the_falloff_of_the_default_wall(tmp_path, capsys):
    scene = build_scene(tmp_path / "scene", grid=3)
    pose = default_pose()
    wall = tmp_path / "wall.json"
    wall.write_text(json.dumps(tilted(35, 1.8, pose).to_dict()))
    assert _session(scene, tmp_path / "flat") == 0
    assert _session(scene, tmp_path / "tilted", "--wall-pose", str(wall)) == 0
    capsys.readouterr()
    flat, tilt = (load_uniformity(tmp_path / d / "uniformity.ti3") for d in ("flat", "tilted"))
    expected = registered_wall_geometry(INTR, pose, tilted(35, 1.8, pose), tilt.pixel)
    assert np.allclose(tilt.distance, expected[0]) and np.allclose(tilt.cos_incidence, expected[1])
    assert np.ptp(tilt.cos_incidence) > 0.3  # the readings really differ across the tilted wall
    wall_reflectance = np.full(WAVELENGTHS.size, 0.95)  # the simulated session's wall
    fits = [fit_falloff(m, wall_reflectance, PIXEL_P, *RESOLUTION) for m in (flat, tilt)]
    pixels = np.random.default_rng(3).uniform([0, 0], RESOLUTION, (100, 2))
    band = slice(8, 70)  # 420–725 nm, where the lamp gives light
    assert np.max(np.abs(fits[1].ratio(pixels)[:, band] / fits[0].ratio(pixels)[:, band] - 1)) < 0.01
    # resuming with other geometry is refused, naming it
    assert _session(scene, tmp_path / "tilted", "--distance", "2") != 0
    assert "wall_pose" in capsys.readouterr().err
    assert _session(scene, tmp_path / "flat", "--wall-pose", str(wall)) != 0
    assert "distance" in capsys.readouterr().err
    assert _session(scene, tmp_path / "x", "--wall-pose", str(wall), "--distance", "2") != 0
    assert "--distance and --wall-pose" in capsys.readouterr().err
