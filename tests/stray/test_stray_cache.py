"""Patches, visibility and form factors come back from the user cache: a second process skips the set-up."""

import numpy as np
import pytest
from corner_factory import build_corner

from colorstation.station import Station


@pytest.fixture
def cache(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv("COLORSTATION_CACHE", str(root))
    return root


def test_a_second_station_reads_the_form_factors_back_and_a_moved_projector_rebuilds(tmp_path, cache):
    path = build_corner(tmp_path / "a", bounces=2)
    first = Station(path).stray.model
    assert {"patches", "visibility", "form_factors"} <= set(first.timings_ms)
    assert list((cache / "interreflection").glob("*.npz"))

    again = Station(path).stray.model
    assert set(again.timings_ms) == {"cache_load"}
    np.testing.assert_allclose(again.F_RP, first.F_RP, rtol=0, atol=0)
    np.testing.assert_allclose(again.F_PP, first.F_PP, rtol=0, atol=0)
    np.testing.assert_allclose(again.patches.receiver_point, first.patches.receiver_point, rtol=0, atol=0)
    field = np.ones((first.patches.n_patches, len(first.ambient[0])))
    np.testing.assert_allclose(again.receiver_XYZ(field, 2), first.receiver_XYZ(field, 2), rtol=1e-6)

    # another projector's position can change which side of a face is lit: a new entry, built
    other = Station(build_corner(tmp_path / "b", bounces=2, extra_projector=True)).stray.model
    assert "form_factors" in other.timings_ms
