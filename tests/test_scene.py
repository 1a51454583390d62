"""Scene loading: a complete scene, and one test per class of bad input."""

import json
import re

import numpy as np
import pytest
from scene_factory import build_scene

from colorstation.errors import SceneError
from colorstation.scene import load_scene


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory):
    return build_scene(tmp_path_factory.mktemp("scene"), grid=5)


@pytest.fixture
def broken(tmp_path, scene_path):
    """Copy the scene directory so each test can break one thing."""
    import shutil

    target = tmp_path / "scene"
    shutil.copytree(scene_path.parent, target)
    return target


def test_loads_complete_scene(scene_path):
    scene = load_scene(scene_path)
    assert scene.schema_version == 1
    assert scene.material_names == ("clay", "primer")
    assert set(np.unique(scene.face_material)) == {0, 1}
    assert scene.projectors["main"].intrinsics.width == 1400
    assert scene.projectors["main"].lut.radiance.shape[:3] == (5, 5, 5)
    assert np.isclose(scene.white.XYZ_n[1], 100.0 / np.pi)
    desired = scene.desired_XYZ("sand")
    assert set(desired) == {"clay", "primer"} and desired["clay"].shape == (3,)


def _expect(path, *patterns):
    with pytest.raises(SceneError) as info:
        load_scene(path)
    message = str(info.value)
    for pattern in patterns:
        assert re.search(pattern, message), message
    return message


def test_missing_scene_file(tmp_path):
    _expect(tmp_path / "nope.toml", "nope.toml", "not found")


def test_missing_referenced_file(broken):
    (broken / "clay.csv").unlink()
    _expect(broken / "scene.toml", r"scene\.toml", r"materials\.clay\.reflectance", "not found")


def test_bad_key_value(broken):
    text = (broken / "scene.toml").read_text().replace("resolution = [1400, 1050]", "resolution = [1400]")
    (broken / "scene.toml").write_text(text)
    _expect(broken / "scene.toml", r"projectors\.main\.resolution", "2 numbers")


def test_unknown_material_in_variant(broken):
    with open(broken / "scene.toml", "a") as fh:
        fh.write("\n[variants.bad]\nchrome = { lab = [50, 0, 0] }\n")
    _expect(broken / "scene.toml", r"variants\.bad\.chrome", "unknown material")


def test_incomplete_grid(broken):
    lines = (broken / "projector.ti3").read_text().splitlines()
    start = lines.index("BEGIN_DATA") + 1
    del lines[start + 3]
    text = "\n".join(lines).replace("NUMBER_OF_SETS 125", "NUMBER_OF_SETS 124")
    (broken / "projector.ti3").write_text(text + "\n")
    _expect(broken / "scene.toml", r"projectors\.main\.measurement", r"projector\.ti3", "not measured")


def test_nan_in_a_spectrum(broken):
    lines = (broken / "clay.csv").read_text().splitlines()
    lines[10] = lines[10].split(",")[0] + ",nan"
    (broken / "clay.csv").write_text("\n".join(lines) + "\n")
    _expect(broken / "scene.toml", r"clay\.csv", "finite")


def test_pose_that_is_not_a_rotation(broken):
    (broken / "pose.json").write_text(
        json.dumps({"rotation": [[2, 0, 0], [0, 1, 0], [0, 0, 1]], "position": [0, 0, 1]})
    )
    _expect(broken / "scene.toml", r"projectors\.main\.pose", r"pose\.json", "orthonormal")


def test_reflection_is_not_a_rotation(broken):
    (broken / "pose.json").write_text(
        json.dumps({"rotation": [[-1, 0, 0], [0, 1, 0], [0, 0, 1]], "position": [0, 0, 1]})
    )
    _expect(broken / "scene.toml", "reflection")


def test_unsupported_schema_version(broken):
    text = "schema_version = 7\n" + (broken / "scene.toml").read_text()
    (broken / "scene.toml").write_text(text)
    _expect(broken / "scene.toml", "schema_version", "unsupported")


def test_unknown_group(broken):
    text = (broken / "scene.toml").read_text().replace('faces = "group:primer"', 'faces = "group:chrome"')
    (broken / "scene.toml").write_text(text)
    _expect(broken / "scene.toml", r"materials\.primer\.faces", "chrome")


def test_a_scene_can_be_loaded_before_its_first_lut_measurement(broken):
    (broken / "projector.ti3").unlink()
    _expect(broken / "scene.toml", r"projectors\.main\.measurement", "not found")
    scene = load_scene(broken / "scene.toml", require_measurements=False)
    assert scene.projectors["main"].lut is None
