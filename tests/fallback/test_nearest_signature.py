"""The nearest kernel is called in one signature, the one a helper process compiles ahead
(fallback/nearest/compiled.py): whether the indices are fresh or read from the disk cache, the pixel
data shaped or broadcast, the metric ΔE*ab or ΔE00."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from colorstation.bench.nearest import random_pixels, synthetic_tetra
from colorstation.fallback.dispatch import PixelContext
from colorstation.fallback.nearest import compiled, search
from colorstation.fallback.nearest.kernels import nearest_kernel


@pytest.fixture
def calls(monkeypatch):
    """The argument types of every kernel call, instead of running the kernel."""
    seen = []
    monkeypatch.setattr(search, "call_kernel", lambda arguments: seen.append(tuple(map(numba.typeof, arguments))))
    return seen


@pytest.mark.parametrize("metric", ["CIE 1976", "CIE 2000"])
def test_fresh_and_cached_indices_give_the_precompiled_signature(calls, metric):
    expected = compiled.signature(metric)
    for _ in range(2):  # a new TetraLUT: the first builds (or loads) the index, the second loads it from disk
        tetra = synthetic_tetra()
        targets, pixels = random_pixels(tetra, 50, seed=3, metric=metric)
        search.nearest_with_delta_E(tetra, targets, pixels)
    assert calls == [expected, expected]


def test_broadcast_pixel_data_give_the_same_signature(calls):
    tetra = synthetic_tetra()
    targets, pixels = random_pixels(tetra, 20, seed=4)
    broadcast = PixelContext(0.2, np.zeros(3), pixels.desired_Lab[0], pixels.XYZ_n)  # one g and colour for all
    search.nearest_with_delta_E(tetra, np.asarray(targets).copy(), broadcast)
    assert calls == [compiled.signature()]


def test_the_provider_names_the_kernel_and_its_signature():
    ((dispatcher, signature),) = compiled.kernels("CIE 1976")
    assert dispatcher is nearest_kernel
    assert signature == compiled.signature("CIE 1976")
    assert len(signature) == nearest_kernel.py_func.__code__.co_argcount
