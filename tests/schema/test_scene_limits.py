"""Broken and absurd scenes give one clear error naming the key, never a traceback, a huge
allocation or a read of a huge file; a file outside the scene's folder is not quoted."""

import os
import shutil
import time

import numpy as np
import pytest
from scene_factory import edit_file

from colorstation.cli import main as colorstation_main
from colorstation.errors import SceneError
from colorstation.io.ti3 import load_lut, write_lut
from colorstation.scene import load_scene
from colorstation.schema import limits


def _refused(path, key, *words):
    t0 = time.monotonic()
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert time.monotonic() - t0 < 20  # nothing huge was allocated or read
    text = str(info.value)
    assert info.value.key == key, text
    for word in words:
        assert word in text, text
    return text


RESOLUTION = "resolution = [1400, 1050]"
INTRINSICS = "intrinsics = { fx = 1650.0, fy = 1650.0, cx = 699.5, cy = 524.5 }"


@pytest.mark.parametrize(
    ("old", "new", "key", "words"),
    [
        (RESOLUTION, "resolution = [200000, 150000]", "projectors.main.resolution", ("200000 × 150000", "16384")),
        (RESOLUTION, "resolution = [9000, 9000]", "projectors.main.resolution", ("81 M pixels",)),
        (INTRINSICS, INTRINSICS.replace("cx = 699.5", "cx = 1e300"), "projectors.main.intrinsics.cx", ("1e+300",)),
        (INTRINSICS, INTRINSICS.replace("fx = 1650.0", "fx = 1e300"), "projectors.main.intrinsics.fx", ("1e+300",)),
        (INTRINSICS, INTRINSICS.replace("cy = 524.5", "cy = -1e9"), "projectors.main.intrinsics.cy", ("-1e+09",)),
        ("illuminance = 100.0", "illuminance = 1e308", "design.illuminance", ("1e+308", "sunlight")),
        ("lab = [55.0, 6.0, 18.0]", "lab = [-40.0, 6.0, 18.0]", "variants.sand.clay.lab", ("L* = -40",)),
        ("lab = [55.0, 6.0, 18.0]", "lab = [1e6, 6.0, 18.0]", "variants.sand.clay.lab", ("L* = 1e+06",)),
        ("lab = [55.0, 6.0, 18.0]", "lab = [55.0, 6.0, 1e9]", "variants.sand.clay.lab", ("b*",)),
        ("[variants.sand]", "[variants.empty]\n[variants.sand]", "variants.empty", ("no material colour",)),
        (
            'pose = "pose.json"',
            'pose = "pose.json"\ntracking = { body = -1, target_to_projector = "pose.json" }',
            "projectors.main.tracking.body",
            ("body id -1",),
        ),
    ],
)
def test_absurd_values_are_refused_naming_the_key(scene, old, new, key, words):
    edit_file(scene, old, new)
    _refused(scene, key, *words)


def test_physical_extremes_still_load(scene):
    edit_file(scene, INTRINSICS, INTRINSICS.replace("cy = 524.5", "cy = 1575.0"))  # full lens shift
    edit_file(scene, "lab = [55.0, 6.0, 18.0]", "lab = [100.0, 6.0, 18.0]")
    edit_file(scene, "illuminance = 100.0", "illuminance = 2000.0")
    edit_file(scene, RESOLUTION, "resolution = [8192, 4320]")
    assert load_scene(scene).projectors["main"].intrinsics.width == 8192


def test_symlink_loops_for_mesh_and_lut(scene):
    folder = scene.parent
    os.symlink(folder / "b.obj", folder / "a.obj")
    os.symlink(folder / "a.obj", folder / "b.obj")
    edit_file(scene, 'path = "panel.obj"', 'path = "a.obj"')
    _refused(scene, "mesh.path", "loop of symbolic links")
    edit_file(scene, 'path = "a.obj"', 'path = "panel.obj"')
    os.symlink(folder / "self.ti3", folder / "self.ti3")
    edit_file(scene, 'measurement = "projector.ti3"', 'measurement = "self.ti3"')
    _refused(scene, "projectors.main.measurement", "loop of symbolic links")


def test_a_2_gb_obj_is_refused_before_it_is_read(scene):
    big = scene.parent / "big.obj"
    with big.open("wb") as f:  # sparse: no disk space, no time
        f.truncate(2 * 1024**3)
    edit_file(scene, 'path = "panel.obj"', 'path = "big.obj"')
    _refused(scene, "mesh.path", "2,048 MiB", f"{limits.MAX_MESH_BYTES // limits.MiB:,} MiB")


def test_a_scene_path_that_is_a_directory_or_a_loop(scene):
    with pytest.raises(SceneError, match="is a directory"):
        load_scene(scene.parent)
    os.symlink(scene.parent / "x.toml", scene.parent / "x.toml")
    with pytest.raises(SceneError, match="loop of symbolic links"):
        load_scene(scene.parent / "x.toml")


def test_a_lut_whose_black_is_brighter_than_its_white(scene):
    lut = load_lut(scene.parent / "projector.ti3")
    nodes = np.stack(np.meshgrid(*lut.nodes, indexing="ij"), -1).reshape(-1, 3)
    radiance = lut.radiance.reshape(len(nodes), -1)
    write_lut(scene.parent / "projector.ti3", 1 - nodes, radiance)  # every row's drive inverted
    _refused(scene, "projectors.main.measurement", "black node is brighter than the white node")


def test_a_spectrum_outside_the_scene_folder_is_not_quoted(scene, tmp_path):
    secret = tmp_path / "secret.csv"
    secret.write_text("wavelength_nm,SECRET-HEADER\n380,SECRET-VALUE-1\n780,hunter2\n")
    edit_file(scene, 'reflectance = "clay.csv"', f'reflectance = "{secret}"')
    text = _refused(scene, "materials.clay.reflectance", "outside the scene's folder")
    assert "SECRET" not in text and "hunter2" not in text
    inside = scene.parent / "broken.csv"  # inside the folder the reader's message is kept
    shutil.copy(secret, inside)
    edit_file(scene, f'reflectance = "{secret}"', 'reflectance = "broken.csv"')
    assert "outside the scene's folder" not in _refused(scene, "materials.clay.reflectance")


def test_the_cli_reports_a_broken_scene_in_one_line(scene, capsys, tmp_path):
    edit_file(scene, RESOLUTION, "resolution = [200000, 150000]")
    code = colorstation_main(["compensate", str(scene), "--variant", "sand", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "projectors.main.resolution" in err
    assert not (tmp_path / "out").exists()


def test_a_pose_file_of_deeply_nested_brackets(scene):
    (scene.parent / "pose.json").write_text("[" * 100_000)
    _refused(scene, "projectors.main.pose", "nested too deeply")
