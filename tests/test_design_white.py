"""``[design] illuminant = "room"`` and CAT16 ``adaptation``: desired colours under the room's light."""

import re
from pathlib import Path

import colour
import numpy as np
import pytest
from scene_factory import SPECTRA, build_scene

from colorstation.colorimetry import XYZ_to_Lab, reflected_XYZ, spectral_to_XYZ
from colorstation.errors import SceneError
from colorstation.scene import load_scene

DEMO = Path(__file__).resolve().parents[1] / "measurements" / "demo"


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory):
    return build_scene(tmp_path_factory.mktemp("design"))


def with_design(path: Path, design: str, ambient: bool = True) -> Path:
    text = re.sub(r"\[design\]\n[^\[]*", "[design]\n" + design + "\n\n", path.read_text())
    if not ambient:
        text = re.sub(r"\[ambient\]\n(?:[^\n]+\n)*", "", text)
    out = path.with_name("variant_design.toml")
    out.write_text(text)
    return out


def xy(XYZ):
    return np.asarray(XYZ)[:2] / np.sum(XYZ)


def test_room_light_is_the_design_illuminant(scene_path):
    scene = load_scene(with_design(scene_path, 'illuminant = "room"\nilluminance = 150.0'))
    room = SPECTRA["room"]
    assert xy(scene.white.XYZ_n) == pytest.approx(xy(spectral_to_XYZ(room)), abs=1e-7)
    assert scene.white.XYZ_n[1] == pytest.approx(150.0 / np.pi)
    E = room * 150.0 / spectral_to_XYZ(room)[1]
    assert scene.desired_XYZ("paint")["clay"] == pytest.approx(
        reflected_XYZ(E, SPECTRA["paint"]), rel=1e-6
    )  # CSV: 8 digits
    assert scene.white.description == "room light at 150 lx"


def test_room_light_keeps_its_own_level_without_an_illuminance(scene_path):
    scene = load_scene(with_design(scene_path, 'illuminant = "room"'))
    assert scene.white.XYZ_n[1] == pytest.approx(spectral_to_XYZ(SPECTRA["room"])[1] / np.pi, rel=1e-6)


def test_cat16_carries_the_illuminant_white_to_the_adapted_one(scene_path):
    plain = load_scene(with_design(scene_path, 'illuminant = "A"\nilluminance = 100.0'))
    scene = load_scene(with_design(scene_path, 'illuminant = "A"\nilluminance = 100.0\nadaptation = "D65"'))
    d65 = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]
    assert xy(scene.white.XYZ_n) == pytest.approx(d65, abs=1e-9)
    assert scene.white.XYZ_n[1] == pytest.approx(plain.white.XYZ_n[1])
    assert scene.white.adapted(plain.white.XYZ_n) == pytest.approx(scene.white.XYZ_n, rel=1e-9)
    expected = colour.chromatic_adaptation(
        plain.desired_XYZ("paint")["clay"], plain.white.XYZ_n, scene.white.XYZ_n, method="Von Kries", transform="CAT16"
    )
    assert scene.desired_XYZ("paint")["clay"] == pytest.approx(expected, rel=1e-9)
    # a neutral paint stays neutral for the adapted observer
    grey = XYZ_to_Lab(scene.white.adapted(0.4 * plain.white.XYZ_n), scene.white.XYZ_n)
    assert grey[1:] == pytest.approx([0.0, 0.0], abs=1e-6)
    assert scene.white.description == "A at 100 lx, CAT16 to D65"
    # lab and xyz colours are not what the illuminant makes: they stay as given
    assert scene.desired_XYZ("paint")["primer"] == pytest.approx([12.0, 12.5, 11.0])


def test_room_needs_an_ambient_table(scene_path):
    with pytest.raises(SceneError) as err:
        load_scene(with_design(scene_path, 'illuminant = "room"', ambient=False))
    assert err.value.key == "design.illuminant" and "ambient" in str(err.value)


def test_the_demo_offers_both_design_whites():
    d50 = load_scene(DEMO / "scene.toml")
    room = load_scene(DEMO / "room_light.toml")
    assert d50.white.description == "D50 at 150 lx"
    assert room.white.description == "room light at 120 lx"
    assert xy(room.white.XYZ_n)[0] > xy(d50.white.XYZ_n)[0] + 0.02  # the room is warm
