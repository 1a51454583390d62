"""A compensation run's outputs are written as a set: all of them or none, never a mix."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from colorstation.errors import ColorstationError
from colorstation.io import outputs
from colorstation.io.outputs import OutputSet


def frame(name, value, shape=(4, 6)):
    return SimpleNamespace(
        name=name,
        rgb=np.full((*shape, 3), value, dtype=np.float32),
        delta_E=np.full(shape, value, dtype=np.float32),
        mask=np.ones(shape, dtype=np.uint8),
    )


def write_set(directory, variant, names, value):
    with OutputSet(directory) as out:
        for name in names:
            out.write_projector(frame(name, value))
        out.write_stats({"variant": variant, "projectors": {n: {} for n in names}})


def read_set(directory):
    stats = json.loads((directory / "stats.json").read_text())
    values = {n: float(np.load(directory / f"{n}.rgb.npy")[0, 0, 0]) for n in stats["projectors"]}
    return stats["variant"], values, sorted(p.name for p in directory.iterdir())


def test_a_set_is_written_with_its_file_list(tmp_path):
    write_set(tmp_path / "out", "sand", ["main", "rear"], 0.25)
    variant, values, files = read_set(tmp_path / "out")
    assert (variant, values) == ("sand", {"main": 0.25, "rear": 0.25})
    listed = json.loads((tmp_path / "out" / "stats.json").read_text())["files"]
    assert files == sorted([*listed, "stats.json"]) and len(listed) == 8


def test_a_failure_part_way_leaves_the_previous_set_untouched(tmp_path, monkeypatch):
    out_dir = tmp_path / "out"
    write_set(out_dir, "sand", ["main", "rear"], 0.25)
    before = read_set(out_dir)
    real = outputs.write_projector_outputs
    calls = []

    def fail_on_second(directory, f):
        calls.append(f.name)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(directory, f)

    monkeypatch.setattr(outputs, "write_projector_outputs", fail_on_second)
    with pytest.raises(OSError, match="No space"):
        write_set(out_dir, "red", ["main", "rear"], 0.75)
    assert calls == ["main", "rear"] and read_set(out_dir) == before  # no staging folder left either


def test_an_error_in_the_block_changes_nothing(tmp_path):
    write_set(tmp_path, "sand", ["main"], 0.25)
    before = read_set(tmp_path)
    with pytest.raises(ColorstationError), OutputSet(tmp_path) as out:
        out.write_projector(frame("main", 0.5))
        raise ColorstationError("the solve of the second projector failed")
    assert read_set(tmp_path) == before


def test_a_new_set_removes_the_old_sets_other_files_and_keeps_foreign_ones(tmp_path):
    write_set(tmp_path, "sand", ["main", "rear"], 0.25)
    (tmp_path / "notes.txt").write_text("mine")
    write_set(tmp_path, "red", ["main"], 0.75)
    variant, values, files = read_set(tmp_path)
    assert (variant, values) == ("red", {"main": 0.75})
    assert not any(f.startswith("rear.") for f in files) and (tmp_path / "notes.txt").read_text() == "mine"


def test_a_forged_file_list_removes_nothing_outside_the_set(tmp_path):
    (tmp_path / "keep.txt").write_text("x")
    (tmp_path / "stats.json").write_text(json.dumps({"files": ["../keep.txt", "keep.txt", "/etc/passwd"]}))
    write_set(tmp_path, "red", ["main"], 0.5)
    assert (tmp_path / "keep.txt").exists()


def test_an_unwritable_directory_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ColorstationError, match="cannot create output directory"):
        write_set(blocker / "out", "sand", ["main"], 0.1)
