"""The split's image writer (colorstation.split.images) against its numpy reference, serial and parallel builds."""

import numpy as np
import pytest

from colorstation.lut.linearize import ToneCurve, ToneCurves
from colorstation.split.images import images_kernel, images_reference, images_serial, write_images


def _case(rng, n=6000, m=4000, pixels=9000):
    nodes = np.linspace(0.0, 1.0, 9)
    curves = ToneCurves(tuple(ToneCurve(nodes, nodes ** (2.2 + 0.1 * c)) for c in range(3)))
    index = np.sort(rng.choice(pixels, n, replace=False))
    rows = np.sort(rng.choice(n, m, replace=False))
    u = rng.uniform(-0.05, 1.05, (n, 3))  # beyond the cube on both sides: the drive is clipped
    u[rows[:5], 1] = np.nan
    dE = rng.uniform(0.0, 1.0, m)
    dE[7] = np.nan  # not solved
    return rows, index, u, curves.uniform_inverse, dE, rng.normal(50, 20, (m, 3)), pixels


def _images(pixels):
    return (
        np.full((pixels, 3), 7.0, dtype=np.float32),
        np.full(pixels, 1, dtype=np.uint8),
        np.full(pixels, 9.0, dtype=np.float32),
        np.full((pixels, 3), 5.0, dtype=np.float32),
    )


@pytest.mark.parametrize("kernel", [images_kernel, images_serial], ids=["parallel", "serial"])
def test_the_image_writer_is_the_numpy_path(kernel):
    rows, index, u, table, dE, Lab, pixels = _case(np.random.default_rng(4))
    got, want = _images(pixels), _images(pixels)
    kernel(rows, index, u, table, dE, Lab, 3, 2, 0.5, *got)
    images_reference(rows, index, u, table, dE, Lab, 3, 2, 0.5, *want)
    for a, b in zip(got, want):
        assert np.array_equal(a, b, equal_nan=True)
    rgb, mask = got[0], got[1]
    at = index[rows]
    assert np.isnan(rgb[at[:5], 1]).all() and np.nanmin(rgb[at]) == 0.0 and np.nanmax(rgb[at]) == 1.0
    assert set(np.unique(mask[at])) == {2, 3} and mask[at[7]] == 2
    untouched = np.setdiff1d(np.arange(pixels), at)
    assert np.all(mask[untouched] == 1) and np.all(rgb[untouched] == 7.0)


def test_the_images_in_blocks_are_the_whole_and_each_block_asks_whether_to_stop(monkeypatch):
    from colorstation.split import images as module

    rows, index, u, table, dE, Lab, pixels = _case(np.random.default_rng(5))
    whole, parts = _images(pixels), _images(pixels)
    write_images(rows, index, u, table, dE, Lab, (3, 2), 0.5, whole)
    monkeypatch.setattr(module, "BLOCK", 1000)
    calls = []
    write_images(rows, index, u, table, dE, Lab, (3, 2), 0.5, parts, lambda: calls.append(1))
    assert len(calls) == 4
    for a, b in zip(whole, parts):
        assert np.array_equal(a, b, equal_nan=True)
