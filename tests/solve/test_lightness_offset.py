"""A_g "auto" (Siegl eq. 7–8): the smallest lightness offset with which no pixel needs negative light."""

import json

import numpy as np
import pytest
from scene_factory import build_scene

from colorstation.cli import main
from colorstation.colorimetry import Lab_to_XYZ
from colorstation.errors import ColorstationError
from colorstation.solve.frame import MASK_FALLBACK, SolveOptions
from colorstation.solve.lightness import desired_per_material
from colorstation.solve.offset import below_black, count_below_black, required_offset
from colorstation.station import Station

XYZ_N = np.array([96.4, 100.0, 82.5])
DARK = {"dark": {"clay": "lab = [4.0, 3.0, 2.0]", "primer": "lab = [6.0, -2.0, 1.0]"}}
BRIGHT = {"sand": {"clay": "lab = [55.0, 6.0, 18.0]", "primer": "lab = [60.0, -4.0, 8.0]"}}


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """The test panel with a dark variant that needs negative light and a bright one that does not."""
    return build_scene(tmp_path_factory.mktemp("offset"), variants={**DARK, **BRIGHT})


@pytest.fixture(scope="module")
def station(scene):
    return Station(scene)


@pytest.mark.parametrize("Lab", [(20.0, 30.0, -40.0), (50.0, -20.0, 60.0), (5.0, 0.0, 0.0)])
def test_the_closed_form_offset_is_the_smallest_that_clears_the_floor(Lab):
    rng = np.random.default_rng(3)
    floor = rng.uniform(0.5, 15.0, (200, 3))
    Lab = np.array(Lab)
    need = required_offset(floor, Lab, XYZ_N)
    for i in range(0, 200, 7):
        lifted = Lab_to_XYZ(Lab + [need[i], 0, 0], XYZ_N)
        assert np.all(lifted >= floor[i] * (1 - 1e-9))
        short = Lab_to_XYZ(Lab + [need[i] - 0.05, 0, 0], XYZ_N)
        assert below_black(floor[i : i + 1], short)[0]


def test_auto_lifts_every_pixel_above_its_floor_and_frees_them(station):
    luts = station.luts("main")
    geometry = station.geometry("main", scale=0.25)
    manual = SolveOptions(out_of_gamut="black")
    assert count_below_black(luts, geometry, desired_per_material(station.scene, "dark", manual)) > 0

    offset = station.lightness_offset(["main"], "dark", SolveOptions(lightness_offset="auto"), {}, {"main": geometry})
    assert offset > 0
    lifted = SolveOptions(lightness_offset=offset)
    assert count_below_black(luts, geometry, desired_per_material(station.scene, "dark", lifted)) == 0
    # the smallest: a little less leaves pixels below their black again
    less = SolveOptions(lightness_offset=offset - 0.1)
    assert count_below_black(luts, geometry, desired_per_material(station.scene, "dark", less)) > 0

    before = station.solve("main", "dark", manual, geometry=geometry)
    after = station.solve("main", "dark", SolveOptions(lightness_offset="auto"), geometry=geometry)
    assert after.lightness_offset == pytest.approx(offset)
    assert np.sum(after.mask == MASK_FALLBACK) < np.sum(before.mask == MASK_FALLBACK)


def test_auto_is_zero_when_no_pixel_needs_negative_light(station):
    geometry = station.geometry("main", scale=0.25)
    options = SolveOptions(lightness_offset="auto")
    assert station.lightness_offset(["main"], "sand", options, {}, {"main": geometry}) == 0.0
    assert station.solve("main", "sand", options, geometry=geometry).lightness_offset == 0.0


def test_a_bad_offset_is_named():
    with pytest.raises(ColorstationError, match="lightness_offset"):
        SolveOptions(lightness_offset="automatic")
    assert SolveOptions(lightness_offset=" AUTO ").lightness_offset == "auto"


def test_compensate_reports_the_offset_it_used(scene, tmp_path, capsys):
    out = tmp_path / "out"
    cmd = ["compensate", str(scene), "--variant", "dark", "--out", str(out)]
    assert main([*cmd, "--lightness-offset", "auto"]) == 0
    stats = json.loads((out / "stats.json").read_text())
    assert stats["lightness"]["A_g_auto"] is True
    assert stats["lightness"]["A_g"] > 0
    assert stats["projectors"]["main"]["lightness_offset"] == pytest.approx(stats["lightness"]["A_g"])
    with pytest.raises(SystemExit) as bad:
        main([*cmd, "--lightness-offset", "lots"])
    assert bad.value.code == 2 and "auto" in capsys.readouterr().err
