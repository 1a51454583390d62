"""Unknown scene keys and tables warn with the nearest valid name; known ones stay quiet."""

import subprocess
import sys

import pytest
from scene_factory import edit_file

from colorstation.errors import SceneWarning
from colorstation.scene import load_scene
from colorstation.schema.keys import SCENE_KEYS, unknown_keys


def test_the_factory_scene_has_no_unknown_key(scene, recwarn):
    load_scene(scene)
    assert [w for w in recwarn if issubclass(w.category, SceneWarning)] == []


@pytest.mark.parametrize(
    ("old", "new", "key", "near"),
    [
        ("floor_ratio", "floor_raito", "ambient.floor_raito", "'floor_ratio'"),
        ("[projectors.main]", "[projectors.main]\nresolutoin = [1, 1]", "projectors.main.resolutoin", "'resolution'"),
        ("fx =", "fxx = 1.0, fx =", "projectors.main.intrinsics.fxx", "'fx'"),
        ("[design]", "[desing]\nbounces = 2\n[design]", "desing", "'design'"),
        ("[mesh]", "[mesh]\npaht = 'x.obj'", "mesh.paht", "'path'"),
    ],
)
def test_a_misspelt_key_warns_with_the_nearest_name(scene, old, new, key, near):
    edit_file(scene, old, new)
    with pytest.warns(SceneWarning) as record:
        load_scene(scene)
    texts = [str(w.message) for w in record if issubclass(w.category, SceneWarning)]
    assert len(texts) == 1, texts
    assert f"{scene}: {key}: unknown" in texts[0] and f"did you mean {near}" in texts[0]


def test_a_key_with_no_near_name_lists_the_valid_ones():
    found = dict(unknown_keys({"mesh": {"path": "a.obj", "zzzz": 1}}))
    assert list(found) == ["mesh.zzzz"] and "valid: path" in found["mesh.zzzz"]


def test_user_names_are_not_checked_but_their_contents_are():
    data = {
        "materials": {"anything": {"reflectance": "r.csv", "face": "all"}},
        "variants": {"mine": {"anything": {"lab": [50, 0, 0], "lba": [1, 2, 3]}}},
        "fiducials": {"corner_a": [0, 0, 0], "corner_b": [1, 0, 0]},
    }
    assert sorted(k for k, _ in unknown_keys(data)) == ["materials.anything.face", "variants.mine.anything.lba"]


def test_keys_other_issues_add_are_known():
    data = {
        "interreflection": {"bounces": 2},
        "design": {"illuminant": "room", "illuminance": 100, "adaptation": "CAT16"},
        "projectors": {"p": {"uniformity": {"measurement": "u.csv", "reflectance": "tile.csv"}}},
        "fiducials": {"a": [0, 0, 0]},
    }
    assert list(unknown_keys(data)) == []
    assert "uniformity" in SCENE_KEYS["projectors.*"]


def test_the_cli_prints_one_warning_line(scene):
    edit_file(scene, "floor_ratio", "floor_raito")
    code = (
        "import sys, colorstation.cli as c, colorstation.scene as s\n"
        "c.print_warnings('colorstation test')\n"
        f"s.load_scene({str(scene)!r})\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    lines = [line for line in run.stderr.splitlines() if "warning" in line]
    assert lines == [
        f"colorstation test: warning: {scene}: ambient.floor_raito: unknown key 'floor_raito' "
        "in [ambient] is ignored; did you mean 'floor_ratio'?"
    ]
