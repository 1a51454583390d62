"""Each schema test edits its own copy of one factory scene (built once per module)."""

import shutil

import pytest
from scene_factory import build_scene


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    return build_scene(tmp_path_factory.mktemp("schema"), grid=3).parent


@pytest.fixture
def scene(tmp_path, scene_dir):
    """The path of a fresh copy's scene.toml, free to edit."""
    target = tmp_path / "scene"
    shutil.copytree(scene_dir, target)
    return target / "scene.toml"
