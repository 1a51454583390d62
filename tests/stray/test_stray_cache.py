"""Patches, visibility and form factors come back from the user cache: a second process skips the set-up."""

import numpy as np
import pytest
from corner_factory import build_corner

from colorstation.colorimetry import spectral_to_XYZ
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


def test_the_indirect_XYZ_gather_equals_the_spectral_radiosity(tmp_path, cache):
    """receiver_XYZ contracts the last bounce in XYZ; the spectral E_ind of the same bounces must agree."""
    station = Station(build_corner(tmp_path, bounces=2))
    model = station.stray.model
    rng = np.random.default_rng(5)
    E = rng.random((model.patches.n_patches, len(model.ambient[0])))
    R = np.array([station.scene.materials[n].reflectance for n in station.scene.material_names])
    for bounces in (1, 2, 3):
        want = spectral_to_XYZ(model.indirect_irradiance(E, bounces) * R[model.receiver_material] / np.pi)
        np.testing.assert_allclose(model.receiver_XYZ(E, bounces), want, rtol=1e-4, atol=1e-6 * want.max())
