"""The solve tests' projector simulator and their station on the test panel (one of each per module)."""

import pytest
from scene_factory import build_scene

from colorstation.simulate.projector import ProjectorModel
from colorstation.station import Station


@pytest.fixture(scope="module")
def model():
    return ProjectorModel.default()


@pytest.fixture(scope="module")
def station(tmp_path_factory, model):
    return Station(build_scene(tmp_path_factory.mktemp("panel"), model=model))
