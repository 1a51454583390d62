"""The region file of `colorstation plan poses`: keys, constraints, clear errors."""

import warnings

import numpy as np
import pytest

from colorstation.errors import ColorstationError, SceneWarning
from colorstation.plan.region import load_region

BOX = "position_min = [-1, -2, 0.5]\nposition_max = [1, -1, 1.5]\naim = [0, 0, 0]\n"


def write(tmp_path, text):
    path = tmp_path / "region.toml"
    path.write_text(text)
    return path


def test_region_reads_box_aim_and_constraints(tmp_path):
    region = load_region(
        write(tmp_path, BOX + "min_distance = 0.8\nmin_lit = 0.5\n[[avoid]]\nmin = [-1, -2, 0.5]\nmax = [0, -1.5, 1]\n")
    )
    np.testing.assert_allclose(region.size, [2, 1, 1])
    assert region.min_distance == pytest.approx(0.8) and region.min_lit == pytest.approx(0.5)
    inside = region.in_avoided_box(np.array([[-0.5, -1.8, 0.7], [0.5, -1.8, 0.7]]))
    assert inside.tolist() == [True, False]


def test_unknown_keys_warn_with_the_nearest_name(tmp_path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        region = load_region(
            write(tmp_path, BOX + "min_distanse = 1.0\n[[avoid]]\nmin = [0, 0, 0]\nmaxx = [1, 1, 1]\nmax = [1, 1, 1]\n")
        )
    texts = [str(w.message) for w in caught if issubclass(w.category, SceneWarning)]
    assert any("min_distanse" in t and "'min_distance'" in t for t in texts)
    assert any("maxx" in t and "'max'" in t for t in texts)
    assert region.min_distance == 0.0  # the misspelt key did nothing, and said so
    assert len(region.warnings) == 2


@pytest.mark.parametrize(
    "text, key",
    [
        ("position_min = [-1, -2, 0.5]\nposition_max = [1, -1, 1.5]\n", "aim"),
        ("position_min = [1, -2, 0.5]\nposition_max = [-1, -1, 1.5]\naim = [0, 0, 0]\n", "position_max"),
        (BOX.replace("aim = [0, 0, 0]", 'aim = [0, "x", 0]'), "aim"),
        (BOX + "min_lit = 1.5\n", "min_lit"),
        (BOX + "min_distance = -1\n", "min_distance"),
        (BOX + "avoid = [1, 2]\n", "avoid"),
    ],
)
def test_bad_region_names_file_and_key(tmp_path, text, key):
    path = write(tmp_path, text)
    with pytest.raises(ColorstationError) as info:
        load_region(path)
    assert info.value.key == key
    assert str(path.name) in str(info.value)


def test_missing_region_file_is_an_error(tmp_path):
    with pytest.raises(ColorstationError, match="not found"):
        load_region(tmp_path / "nope.toml")
