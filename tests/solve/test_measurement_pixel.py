"""A LUT measured on the object needs its pixel p, and p must land on a material: errors name the key."""

import re

import pytest
from scene_factory import build_scene, write_pose

from colorstation.errors import SceneError
from colorstation.poses import look_at
from colorstation.station import Station


@pytest.fixture
def measured_on_object(tmp_path):
    return build_scene(tmp_path, grid=3, measure_on_object=True)


def test_a_lut_measured_on_the_object_without_its_pixel_is_refused(measured_on_object):
    ti3 = measured_on_object.parent / "projector.ti3"
    ti3.write_text(re.sub(r".*MEASUREMENT_PIXEL.*\n", "", ti3.read_text()))
    with pytest.raises(SceneError, match="no MEASUREMENT_PIXEL") as error:
        Station(measured_on_object).luts("main")
    assert error.value.key == "projectors.main.measurement"
    assert "MEASUREMENT_PIXEL" in error.value.expected


def test_a_measurement_pixel_that_misses_the_object_is_refused(measured_on_object):
    away = look_at((0.0, 0.0, 1.5), (0.0, 0.0, 3.0), up=(0, 1, 0))
    write_pose(measured_on_object.parent / "measure_pose.json", away)
    with pytest.raises(SceneError, match="misses the mesh") as error:
        Station(measured_on_object).luts("main")
    assert error.value.key == "projectors.main.measurement_pose"
    assert error.value.expected == "a pose whose pixel p hits the object"
