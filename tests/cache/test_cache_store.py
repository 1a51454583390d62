"""The user cache: round trips, keys, corruption, concurrency, switched off, unwritable."""

import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from colorstation.cache import location, store
from colorstation.cache.codec import from_arrays, to_arrays
from colorstation.invert import TetraLUT, invert
from colorstation.invert.binindex import BinIndex

CODE = (__name__,)


@dataclass(frozen=True)
class Inner:
    a: np.ndarray
    label: str


@dataclass(frozen=True)
class Outer:
    x: np.ndarray
    parts: tuple
    empty: tuple
    names: dict
    maybe: np.ndarray | None
    scale: float
    inner: Inner


def _outer() -> Outer:
    frozen = np.arange(6.0).reshape(2, 3)
    frozen.setflags(write=False)
    return Outer(
        x=frozen,
        parts=(np.ones(2), np.zeros(3, dtype=np.int32)),
        empty=(),
        names={"skin": np.array([0, 2]), "trim": np.array([1])},
        maybe=None,
        scale=0.25,
        inner=Inner(np.array([1.5]), "door"),
    )


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    root = tmp_path / "cache"
    monkeypatch.setenv("COLORSTATION_CACHE", str(root))
    return root


def _tetra_inputs(seed=0):
    rng = np.random.default_rng(seed)
    nodes = [np.array([0.0, 0.3, 1.0])] * 3
    grid = np.stack(np.meshgrid(*nodes, indexing="ij"), axis=-1)
    XYZ = grid @ np.array([[41.0, 21.0, 2.0], [36.0, 72.0, 12.0], [18.0, 7.0, 95.0]]) + 0.5
    return nodes, XYZ + rng.uniform(0, 0.1, XYZ.shape)


def test_codec_round_trip_keeps_values_kinds_and_read_only_flags():
    back = from_arrays(Outer, to_arrays(_outer()))
    assert np.array_equal(back.x, _outer().x) and not back.x.flags.writeable
    assert [p.dtype for p in back.parts] == [np.float64, np.int32]
    assert back.empty == () and back.maybe is None and back.scale == 0.25
    assert sorted(back.names) == ["skin", "trim"] and np.array_equal(back.names["skin"], [0, 2])
    assert back.inner.label == "door" and np.array_equal(back.inner.a, [1.5])


def test_codec_refuses_what_it_cannot_store():
    @dataclass(frozen=True)
    class Bad:
        f: object

    with pytest.raises(TypeError, match="'f'"):
        to_arrays(Bad(object()))


def test_tetra_lut_from_the_cache_equals_a_fresh_build(cache):
    nodes, XYZ = _tetra_inputs()
    built = TetraLUT.cached_build(nodes, XYZ)
    files = list((cache / "tetra").glob("*.npz"))
    assert len(files) == 1
    loaded = TetraLUT.cached_build(nodes, XYZ)
    assert loaded is not built and isinstance(loaded.index, BinIndex)
    for name in ("XYZ", "vertex_XYZ", "M_XYZ_inv", "M_RGB", "degenerate", "exclusive", "neighbours"):
        assert np.array_equal(getattr(loaded, name), getattr(built, name)), name
        assert not getattr(loaded, name).flags.writeable
    assert np.array_equal(loaded.index.tetra, built.index.tetra)
    targets = np.array([[30.0, 30.0, 30.0], [500.0, 0.0, 0.0]])
    (c1, f1), (c2, f2) = invert(built, targets), invert(loaded, targets)
    assert np.array_equal(f1, f2) and np.allclose(c1[f1], c2[f2], atol=1e-12, rtol=0)


def test_other_inputs_or_code_miss_the_cache(cache):
    nodes, XYZ = _tetra_inputs()
    TetraLUT.cached_build(nodes, XYZ)
    TetraLUT.cached_build(nodes, XYZ * 1.01)
    assert len(list((cache / "tetra").glob("*.npz"))) == 2
    key = store.input_key("k", {"a": np.ones(3)}, CODE)
    assert key != store.input_key("k", {"a": np.ones(3, dtype=np.float32)}, CODE)
    assert key != store.input_key("k", {"a": np.ones(3)}, ("colorstation.cache.codec",))


@pytest.mark.parametrize("damage", ["truncate", "garbage", "foreign"])
def test_a_damaged_entry_is_rebuilt_and_replaced(cache, damage):
    calls = []

    def build():
        calls.append(1)
        return _outer()

    store.cached("demo", {"n": 1}, build, cls=Outer, code=CODE)
    (path,) = (cache / "demo").glob("*.npz")
    data = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        path.write_bytes(b"\x00not a zip file" * 10)
    else:  # a valid file with other arrays under this name: the digest no longer matches
        arrays = dict(np.load(path))
        arrays["x"] = arrays["x"] + 1
        np.savez(path, **arrays)
    result = store.cached("demo", {"n": 1}, build, cls=Outer, code=CODE)
    assert len(calls) == 2 and np.array_equal(result.x, _outer().x)
    again = store.cached("demo", {"n": 1}, build, cls=Outer, code=CODE)
    assert len(calls) == 2 and np.array_equal(again.x, _outer().x)


def test_concurrent_builders_leave_one_valid_entry(cache):
    results, errors = [], []

    def work():
        try:
            results.append(store.cached("race", {"n": 2}, _outer, cls=Outer, code=CODE))
        except Exception as exc:  # the test reports any failure
            errors.append(exc)

    threads = [threading.Thread(target=work) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert not errors and len(results) == 6
    assert len(list((cache / "race").glob("*.npz"))) == 1
    assert list((cache / "race").glob("*.tmp")) == []


def test_switched_off_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("COLORSTATION_CACHE", "off")
    monkeypatch.chdir(tmp_path)
    assert location.cache_dir() is None and "off" in location.cache_dir_text()
    assert store.cached("demo", {"n": 3}, _outer, cls=Outer, code=CODE).scale == 0.25
    assert list(tmp_path.rglob("*.npz")) == []


def test_default_location_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.delenv("COLORSTATION_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert location.cache_dir() == tmp_path / "colorstation"


def test_an_unwritable_cache_costs_a_rebuild_and_one_line(tmp_path, monkeypatch, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("COLORSTATION_CACHE", str(blocker / "cache"))
    monkeypatch.setattr(store, "_warned", set())
    for _ in range(2):
        assert store.cached("demo", {"n": 4}, _outer, cls=Outer, code=CODE).scale == 0.25
    err = capsys.readouterr().err
    assert err.count("cannot write the cache") == 1 and str(blocker) in err


def test_pruning_keeps_the_most_recently_used(cache, monkeypatch):
    monkeypatch.setattr(store, "MAX_ENTRIES", 3)
    for n in range(5):
        store.cached("prune", {"n": n}, _outer, cls=Outer, code=CODE)
    assert len(list((cache / "prune").glob("*.npz"))) == 3


def test_parsed_files_are_keyed_by_their_bytes(cache, tmp_path):
    f = tmp_path / "data.txt"
    f.write_text("one")
    seen = []

    def parse():
        seen.append(f.read_text())
        return _outer()

    for _ in range(2):
        store.cached_file("parsed", f, parse, cls=Outer, code=CODE)
    f.write_text("two")
    store.cached_file("parsed", f, parse, cls=Outer, code=CODE)
    assert seen == ["one", "two"]


BUILDER = """
import sys, time
from dataclasses import dataclass
import numpy as np
from colorstation.cache import store

@dataclass(frozen=True)
class Entry:
    x: np.ndarray

def build():
    with open(sys.argv[1], "a") as log:
        log.write("built\\n")
    time.sleep(2.0)  # long enough for the other process to miss the entry meanwhile
    return Entry(np.arange(4.0))

print(store.cached("shared", {"n": 7}, build, cls=Entry, code=("colorstation.cache.store",)).x.sum())
"""


def test_a_second_process_waits_for_the_first_build_and_loads_it(cache, tmp_path):
    """Two processes missing the same entry at once: one builds, the other loads its result."""
    import subprocess
    import sys

    script, log = tmp_path / "builder.py", tmp_path / "builds.log"
    script.write_text(BUILDER)
    procs = [
        subprocess.Popen([sys.executable, str(script), str(log)], stdout=subprocess.PIPE, text=True) for _ in range(2)
    ]
    outputs = [p.communicate(timeout=120)[0].strip() for p in procs]
    assert [p.returncode for p in procs] == [0, 0]
    assert outputs == ["6.0", "6.0"]
    assert log.read_text().count("built") == 1
    assert len(list((cache / "shared").glob("*.npz"))) == 1
