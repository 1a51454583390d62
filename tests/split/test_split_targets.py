"""The split's inputs at overlap points (colorstation.split.targets) against their numpy reference."""

from types import SimpleNamespace

import numpy as np
import pytest

from colorstation.invert import TOL
from colorstation.split.targets import BLOCK, SERIAL_BELOW, targets, targets_kernel, targets_reference, targets_serial


def _hits(rng, n):
    normal = rng.normal(size=(n, 3))
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    return SimpleNamespace(
        distance=rng.uniform(0.5, 3.0, n),
        cos_incidence=rng.uniform(0.05, 1.0, n),
        point=rng.uniform(-1.0, 1.0, (n, 3)),
        normal=normal,
        material=np.sort(rng.integers(0, 3, n)),
    )


def _tables(rng):
    wanted = np.array([True, False, True])  # material 1 has no desired colour: its points keep zeros
    return wanted, rng.uniform(0.5, 5.0, (3, 3)), rng.uniform(10.0, 60.0, (3, 3)), rng.uniform(-50, 80, (3, 3))


def _outputs(m):
    return np.full((m, 2), np.nan), np.full((m, 3), np.nan), np.full((m, 3), np.nan), np.full((m, 3), np.nan)


@pytest.mark.parametrize("own", [0, 1])
@pytest.mark.parametrize("kernel", [targets_kernel, targets_serial], ids=["parallel", "serial"])
def test_the_targets_kernel_is_the_numpy_path(own, kernel):
    rng = np.random.default_rng(11 + own)
    n = 5000
    hits = _hits(rng, n)
    rows = np.sort(rng.choice(n, 3000, replace=False))
    up = np.array([0.2, -0.3, 0.9]) / np.linalg.norm([0.2, -0.3, 0.9])
    args = (rows, hits.distance, hits.cos_incidence, hits.point, hits.normal, hits.material)
    args += (np.array([0.3, 2.5, 1.7]), up, 0.35, *_tables(rng), own)
    got, want = _outputs(rows.size), _outputs(rows.size)
    kernel(*args, *got)
    targets_reference(*args, *want)
    for a, b in zip(got, want):
        assert np.all(np.isfinite(a))
        assert np.allclose(a, b, rtol=TOL.split_float64, atol=0)
    off = hits.material[rows] == 1
    assert off.any() and np.all(got[1][off] == 0) and np.all(got[2][off] == 0) and np.all(got[3][off] == 0)
    assert np.all(got[2][~off] != 0)
    # the own column is the hit's own form factor, the other's points toward the other lens
    assert np.allclose(got[0][:, own], hits.cos_incidence[rows] / (np.pi * hits.distance[rows] ** 2), rtol=1e-15)


def test_targets_in_blocks_are_the_whole_and_each_block_asks_whether_to_stop(monkeypatch):
    from colorstation.split import targets as module

    rng = np.random.default_rng(3)
    n = 5 * 4096 + 17
    hits = _hits(rng, n)
    rows = np.arange(0, n, 2)
    ambient_model = SimpleNamespace(up=np.array([0.0, 0.0, 1.0]), floor_ratio=0.4)
    tables = _tables(rng)
    whole = targets(rows, hits, np.array([1.0, 2.0, 3.0]), ambient_model, *tables, 1)
    assert rows.size >= SERIAL_BELOW and BLOCK > rows.size
    monkeypatch.setattr(module, "BLOCK", 4096)
    calls = []
    parts = targets(rows, hits, np.array([1.0, 2.0, 3.0]), ambient_model, *tables, 1, lambda: calls.append(1))
    assert len(calls) == -(-rows.size // 4096)
    for a, b in zip(whole, parts):
        assert np.array_equal(a, b)

    def stop():
        calls.append(1)
        if len(calls) > 2:
            raise RuntimeError("cancelled")

    calls.clear()
    with pytest.raises(RuntimeError, match="cancelled"):
        targets(rows, hits, np.array([1.0, 2.0, 3.0]), ambient_model, *tables, 1, stop)
    assert len(calls) == 3
