"""The projector model fitted to sparse readings (colorstation.lut.model)."""

import itertools
from dataclasses import replace

import numpy as np
import pytest

from colorstation.colorimetry import XYZ_to_Lab, delta_E, spectral_to_XYZ
from colorstation.errors import ColorstationError, MeasurementError
from colorstation.io.spectral_lut import SpectralLUT
from colorstation.lut.model.fit import fit_projector, smooth_min
from colorstation.lut.model.sparse import dense_nodes, is_sparse, leave_out, model_lut, uses_model
from colorstation.simulate.physics import radiance_on_surface
from colorstation.simulate.projector import ProjectorModel
from colorstation.spectra import WAVELENGTHS

OBSERVER = "CIE 1931 2 Degree Standard Observer"
TILE = np.full(WAVELENGTHS.size, 0.95)


def readings(model, nodes):
    rgb = np.array(list(itertools.product(*nodes)), dtype=np.float64)
    return rgb, radiance_on_surface(model, rgb, 1.5, 1.0, TILE)


def spectral_lut(model, n):
    nodes = (np.linspace(0, 1, n),) * 3
    _, radiance = readings(model, nodes)
    shape = (n, n, n)
    return SpectralLUT(
        nodes=nodes,
        radiance=radiance.reshape(*shape, -1),
        XYZ_file=spectral_to_XYZ(radiance).reshape(*shape, 3),
        repeats=np.ones(shape, dtype=np.int64),
        spread=np.zeros(shape),
        measurement_pixel=(700.0, 525.0),
        keywords={},
        source="test.ti3",
        warnings=(),
        xyz_agreement=0.0,
    )


def model_error(model, fit, n=3000, seed=0):
    """ΔE*ab (n,) of the fit against the projector at random drive values, white = full drive."""
    rgb = np.random.default_rng(seed).random((n, 3))
    white = spectral_to_XYZ(radiance_on_surface(model, np.ones((1, 3)), 1.5, 1.0, TILE))[0]
    truth = XYZ_to_Lab(spectral_to_XYZ(radiance_on_surface(model, rgb, 1.5, 1.0, TILE)), white)
    return delta_E(XYZ_to_Lab(spectral_to_XYZ(fit.radiance(rgb)), white), truth)


@pytest.mark.parametrize("seed", [None, 2, 3], ids=["default-lamp", "led-2", "led-3"])
def test_5_cubed_fit_predicts_the_projector_between_the_nodes(seed):
    model = ProjectorModel.default() if seed is None else ProjectorModel.random(np.random.default_rng(seed))
    rgb, radiance = readings(model, (np.linspace(0, 1, 5),) * 3)
    de = model_error(model, fit_projector(rgb, radiance, OBSERVER))
    assert de.mean() < 0.1 and np.percentile(de, 99) < 0.35 and de.max() < 0.6


def test_the_white_segment_term_is_found_and_needed():
    model = ProjectorModel.default()
    rgb, radiance = readings(model, (np.linspace(0, 1, 5),) * 3)
    fit = fit_projector(rgb, radiance, OBSERVER, correct=False)
    assert fit.p == 6.0  # the simulator's smooth-min exponent
    assert spectral_to_XYZ(fit.white)[1] > 0
    additive_only = replace(fit, white=np.zeros_like(fit.white))
    assert model_error(model, additive_only).mean() > 5 * model_error(model, fit).mean()


def test_the_fit_passes_through_every_reading_of_an_out_of_family_projector():
    model = ProjectorModel.default()
    rgb, radiance = readings(model, (np.linspace(0, 1, 5),) * 3)
    # A non-additive term the physical part does not know: output sags with the total drive.
    sag = 1.0 / (1.0 + 0.04 * rgb.sum(axis=1, keepdims=True) ** 2)
    fit = fit_projector(rgb, radiance * sag, OBSERVER)
    assert np.allclose(fit.radiance(rgb), radiance * sag, rtol=1e-7, atol=1e-9 * radiance.max())
    assert fit.model_residual.max() > 0.01  # the physics alone misses the sag …
    white = spectral_to_XYZ(radiance[-1] * sag[-1])
    XYZ = spectral_to_XYZ(fit.physical(rgb))
    assert delta_E(XYZ_to_Lab(XYZ, white), XYZ_to_Lab(spectral_to_XYZ(radiance * sag), white)).max() > 0.3


def test_tone_curves_are_recovered_from_the_unmixed_ramps():
    model = ProjectorModel.default()
    rgb, radiance = readings(model, (np.linspace(0, 1, 5),) * 3)
    fit = fit_projector(rgb, radiance, OBSERVER)
    d = np.linspace(0, 1, 101)
    for c, ch in enumerate(fit.ramps.channels):
        drive = np.zeros((101, 3))
        drive[:, c] = d
        assert np.allclose(ch.tone(d), model.tone(drive)[:, c], atol=1e-3)
    assert np.allclose([ch.gamma for ch in fit.ramps.channels], model.gamma, atol=0.01)


def test_missing_ramp_is_a_clear_error():
    model = ProjectorModel.default()
    rgb, radiance = readings(model, (np.linspace(0, 1, 3),) * 3)
    keep = ~((rgb[:, 0] == 1) & (rgb[:, 1] == 0) & (rgb[:, 2] == 0))
    with pytest.raises(MeasurementError, match="R ramp") as info:
        fit_projector(rgb[keep], radiance[keep], OBSERVER)
    assert "100 %" in str(info.value)


def test_smooth_min_limits():
    u = np.array([[0.5, 0.5, 0.5], [0.0, 1.0, 1.0], [0.2, 0.8, 0.9]])
    assert np.allclose(smooth_min(u, 6.0)[:2], [0.5, 0.0])
    assert np.allclose(smooth_min(u, np.inf), [0.5, 0.0, 0.2])
    assert 0.2 < smooth_min(u, 6.0)[2] < 0.2 * 3 ** (1 / 6) + 1e-12


def test_sparse_rule_and_modes():
    model = ProjectorModel.default()
    lut5, lut12 = spectral_lut(model, 5), spectral_lut(model, 12)
    assert is_sparse(lut5) and not is_sparse(lut12)
    assert uses_model(lut5) and not uses_model(lut12)
    assert not uses_model(lut5, "off") and uses_model(lut12, "on")
    same = model_lut(lut12)
    assert same.lut is lut12 and same.fit is None and not same.report.fitted
    with pytest.raises(ColorstationError, match="lut_model"):
        uses_model(lut5, "sometimes")


def test_dense_lut_holds_every_reading_and_reports_the_fit():
    model = ProjectorModel.default()
    lut = spectral_lut(model, 5)
    result = model_lut(lut)
    dense = result.lut
    assert dense.shape == (17, 17, 17)
    idx = [np.searchsorted(d, m) for d, m in zip(dense.nodes, lut.nodes)]
    assert np.allclose(dense.radiance[np.ix_(*idx)], lut.radiance, rtol=1e-7, atol=1e-12)
    assert np.allclose(dense.XYZ_file[np.ix_(*idx)], lut.XYZ_file, rtol=1e-6)
    report = result.report.to_dict()
    assert report["fitted"] and report["grid"] == [5, 5, 5] and report["readings"] == 125
    assert report["residual_max"] < 1e-6
    assert 0 <= report["leave_out_mean"] <= report["leave_out_max"] < 0.2
    assert report["leave_out_n"] == 125 - 13 - 1  # off the three ramps, white kept
    assert "leave-out" in result.report.summary()


def test_leave_out_grows_when_the_grid_cannot_carry_the_projector():
    model = ProjectorModel.random(np.random.default_rng(2))
    sparse = leave_out(*readings(model, (np.linspace(0, 1, 3),) * 3), OBSERVER)
    fine = leave_out(*readings(model, (np.linspace(0, 1, 6),) * 3), OBSERVER)
    assert sparse.mean() > fine.mean()


def test_dense_nodes_merge_the_measured_ones():
    nodes = dense_nodes(np.array([0.0, 0.3, 0.61, 1.0]))
    assert {0.0, 0.3, 0.61, 1.0} <= set(nodes.tolist())
    assert np.all(np.diff(nodes) > 0.02)
