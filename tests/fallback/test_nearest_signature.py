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
    monkeypatch.setattr(
        search, "call_kernel", lambda arguments, metric: seen.append(compiled.argument_types(arguments))
    )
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


def test_a_literal_metric_compiles_that_metric_alone():
    """model._residual on a literal metric types one formula (no ΔE00 maths in a ΔE*ab kernel); on a
    plain int both, chosen at run time; all three agree with the formulas."""
    from numba import njit, types

    from colorstation.fallback.nearest.lab import residual_CIE2000_numpy
    from colorstation.fallback.nearest.model import _residual

    residual = njit(lambda Lab, Lab_des, metric: _residual(Lab, Lab_des, metric))
    Lab, Lab_des = (52.0, 41.0, -17.0), (48.0, 30.0, 5.0)
    pair = types.UniTuple(types.float64, 3)
    expected = {0: np.subtract(Lab, Lab_des), 1: residual_CIE2000_numpy(np.array(Lab_des), np.array(Lab))}
    for code in (0, 1):
        specialised = residual.compile((pair, pair, types.literal(code)))
        assert np.allclose(specialised(Lab, Lab_des, code), expected[code], rtol=0, atol=1e-12)
        assert np.allclose(residual(Lab, Lab_des, code), expected[code], rtol=0, atol=1e-12)
    ir = {sig[2]: text for sig, text in residual.inspect_llvm().items()}
    assert "atan2" not in ir[types.literal(0)]  # the hue angle of ΔE00
    assert "atan2" in ir[types.literal(1)] and "atan2" in ir[types.int64]


def test_the_layout_key_tells_apart_what_numba_types_apart():
    """call_kernel checks numba's types once per _layout: equal layouts must mean equal types."""
    a, b = np.zeros((4, 3)), np.ones((9, 3))
    frozen = a.view()
    frozen.setflags(write=False)
    variants = [a, b, frozen, a.astype(np.float32), a.T, a[::2], np.zeros(4), (a, a), (a, frozen), 1, 2, 1.0]
    for x in variants:
        for y in variants:
            same_layout = compiled._layout(x) == compiled._layout(y)
            assert same_layout == (numba.typeof(x) == numba.typeof(y)) or (
                isinstance(x, int) and isinstance(y, int)  # ints differ by value: the metric is a literal
            ), (x, y)
