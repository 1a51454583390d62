"""A LUT measured on the object needs its pixel p: without it the error names the projector's key."""

import re

import pytest
from scene_factory import build_scene

from colorstation.errors import SceneError
from colorstation.station import Station


def test_a_lut_measured_on_the_object_without_its_pixel_is_refused(tmp_path):
    path = build_scene(tmp_path, grid=3, measure_on_object=True)
    ti3 = tmp_path / "projector.ti3"
    ti3.write_text(re.sub(r".*MEASUREMENT_PIXEL.*\n", "", ti3.read_text()))
    with pytest.raises(SceneError, match="no MEASUREMENT_PIXEL") as error:
        Station(path).luts("main")
    assert error.value.key == "projectors.main.measurement"
    assert "MEASUREMENT_PIXEL" in error.value.expected
