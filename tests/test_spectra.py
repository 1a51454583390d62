import colour
import numpy as np
import pytest

from colorstation.colorimetry import design_white, reflected_XYZ, spectral_to_XYZ
from colorstation.errors import SpectrumError
from colorstation.io.spectrum_files import read_spectrum
from colorstation.spectra import WAVELENGTHS, resample


def test_resample_keeps_working_shape_and_interpolates_coarse_data():
    assert np.allclose(resample(WAVELENGTHS, np.ones(81)), 1.0)
    coarse = resample([400, 500, 600, 700], [0.1, 0.2, 0.3, 0.4])
    assert coarse.shape == (81,)
    assert np.isclose(coarse[WAVELENGTHS == 450][0], 0.15)
    many = resample([380, 480, 580, 680, 780, 800], np.array([[1, 1, 1, 1, 1, 1], [0, 1, 2, 3, 4, 5]]))
    assert many.shape == (2, 81) and np.allclose(many[0], 1)


def test_bad_samples_are_rejected():
    with pytest.raises(SpectrumError, match="increasing"):
        resample([500, 400], [1, 2])
    with pytest.raises(SpectrumError, match="finite"):
        resample([400, 500, 600], [1, np.nan, 2])


def test_csv_reader_errors_name_file_and_line(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("wavelength_nm,value\n400,0.1\n500,abc\n")
    with pytest.raises(SpectrumError, match=r"s\.csv.*line 3"):
        read_spectrum(path)
    with pytest.raises(SpectrumError, match="not found"):
        read_spectrum(tmp_path / "none.csv")


def test_absolute_XYZ_is_683_times_the_cmf_weighted_sum():
    L = np.linspace(0.001, 0.002, 81)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    expected = 683 * 5 * np.array([sum(L[i] * cmfs[w][c] for i, w in enumerate(WAVELENGTHS)) for c in range(3)])
    assert np.allclose(spectral_to_XYZ(L), expected, rtol=1e-9)
    ten = spectral_to_XYZ(np.stack([L, 10 * L]))
    assert np.allclose(ten[1], 10 * ten[0])


def test_design_white_is_a_perfect_diffuser():
    white = design_white("D50", 150.0)
    assert np.isclose(white.XYZ_n[1], 150.0 / np.pi)
    assert np.allclose(reflected_XYZ(white.irradiance, np.ones(81))[1], white.XYZ_n[1])
    assert np.allclose(white.XYZ_n[:2] / white.XYZ_n.sum(), [0.3457, 0.3585], atol=1e-4)
