"""Spectral LUT measurement: load_lut / write_lut round trip, repeats, grid and spectrum checks."""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest

from colorstation.colorimetry import spectral_to_XYZ
from colorstation.errors import MeasurementError
from colorstation.io.cgats import CGATSTable, read_cgats
from colorstation.io.cgats_write import write_cgats
from colorstation.io.spectral_lut import SpectralLUT
from colorstation.io.ti3 import load_lut, lut_to_rows, write_lut
from colorstation.spectra import WAVELENGTHS

R_NODES = [0, 2, 5, 10, 18, 50, 100]
G_NODES = [0, 30, 100]
B_NODES = [0, 100]


def _projector(rgb: np.ndarray) -> np.ndarray:
    """Toy projector: three Gaussian primaries, gamma 2.2, black level; (n, 3) 0…1 -> (n, 81) W sr⁻¹ m⁻² nm⁻¹."""
    primaries = np.exp(-0.5 * ((WAVELENGTHS[None, :] - np.array([[610.0], [545.0], [460.0]])) / 18.0) ** 2)
    primaries *= np.array([[0.004], [0.002], [0.006]])
    black = 2e-5 * np.ones_like(WAVELENGTHS)
    return black + (rgb**2.2) @ primaries


def _grid_rows(r=R_NODES, g=G_NODES, b=B_NODES) -> np.ndarray:
    return np.array(list(itertools.product(r, g, b)), dtype=np.float64) / 100.0


def _index(nodes, pct) -> tuple[int, int, int]:
    return tuple(int(np.argmin(np.abs(n * 100 - p))) for n, p in zip(nodes, pct))


def test_nonuniform_shuffled_grid_round_trip(tmp_path):
    rgb = _grid_rows()
    rng = np.random.default_rng(1)
    rgb = rgb[rng.permutation(len(rgb))]
    radiance = _projector(rgb)
    XYZ = spectral_to_XYZ(radiance)
    path = tmp_path / "left.ti3"
    write_lut(path, rgb, radiance, XYZ, {"MEASUREMENT_PIXEL": "700 525", "INSTRUMENT": "PR-655"})

    lut = load_lut(path)
    assert isinstance(lut, SpectralLUT)
    for nodes, expected in zip(lut.nodes, (R_NODES, G_NODES, B_NODES)):
        np.testing.assert_allclose(nodes, np.array(expected) / 100.0, rtol=1e-15, atol=0)
    assert lut.shape == (7, 3, 2) and lut.radiance.shape == (7, 3, 2, 81)
    for row, pct in enumerate(rgb * 100):
        node = _index(lut.nodes, pct)
        np.testing.assert_allclose(lut.radiance[node], radiance[row], rtol=1e-7)
        np.testing.assert_allclose(lut.XYZ_file[node], XYZ[row], rtol=1e-7)
    np.testing.assert_allclose(lut.XYZ, lut.XYZ_file, rtol=1e-6)
    assert np.all(lut.repeats == 1) and np.all(lut.spread == 0)
    assert lut.warnings == () and lut.xyz_agreement < 1e-6
    assert lut.measurement_pixel == (700.0, 525.0) and lut.keywords["INSTRUMENT"] == "PR-655"
    assert not lut.radiance.flags.writeable

    text = path.read_text().splitlines()
    assert text[0] == "CTI3" and 'COLOR_REP "RGB_XYZ"' in text and 'SPECTRAL_UNITS "W/(sr m^2 nm)"' in text
    assert any(line.startswith("SAMPLE_ID RGB_R RGB_G RGB_B XYZ_X XYZ_Y XYZ_Z SPEC_380 SPEC_385") for line in text)

    again = tmp_path / "again.ti3"
    write_lut(again, *lut_to_rows(lut), lut.keywords)
    lut2 = load_lut(again)
    np.testing.assert_array_equal(lut2.radiance, lut.radiance)
    np.testing.assert_array_equal(lut2.XYZ_file, lut.XYZ_file)
    for a, b in zip(lut2.nodes, lut.nodes):
        np.testing.assert_allclose(a, b, rtol=1e-15, atol=0)
    assert lut2.keywords["CREATED"] == lut.keywords["CREATED"] and lut2.measurement_pixel == (700.0, 525.0)


@pytest.mark.parametrize("with_xyz", [True, False])
def test_repeats_are_averaged_and_spread_reported(tmp_path, with_xyz):
    rgb = _grid_rows([0, 100], [0, 100], [0, 100])
    radiance = _projector(rgb)
    white = len(rgb) - 1
    rgb = np.vstack([rgb, rgb[[white, white]]])
    radiance = np.vstack([radiance, radiance[white] * 1.02, radiance[white] * 0.98])
    XYZ = spectral_to_XYZ(radiance) if with_xyz else None
    path = tmp_path / "rep.ti3"
    write_lut(path, rgb, radiance, XYZ)

    lut = load_lut(path)
    assert lut.repeats[1, 1, 1] == 3 and lut.repeats.sum() == 10
    np.testing.assert_allclose(lut.radiance[1, 1, 1], radiance[white], rtol=1e-7)
    np.testing.assert_allclose(lut.spread[1, 1, 1], np.std([1.0, 1.02, 0.98], ddof=1), rtol=1e-5)
    assert np.count_nonzero(lut.spread) == 1
    (warning,) = lut.warnings
    assert "1 of 8 nodes measured more than once" in warning and "2.00%" in warning
    assert "(100, 100, 100) %" in warning


def test_incomplete_grid_lists_missing_nodes(tmp_path):
    rgb = _grid_rows()
    keep = ~np.all(np.isclose(rgb * 100, [5, 30, 100]), axis=1)
    path = tmp_path / "gap.ti3"
    write_lut(path, rgb[keep], _projector(rgb[keep]))
    with pytest.raises(
        MeasurementError,
        match=r"1 of the 42 grid nodes \(7 × 3 × 2\) are not measured: "
        r"\(5, 30, 100\) %",
    ):
        load_lut(path)


def _edit(path, row: int, field: str, value: str) -> None:
    tables = read_cgats(path)
    tables[0].rows[row][tables[0].index(field)] = value
    write_cgats(path, tables)


def test_nan_in_spectrum_names_sample_and_band(tmp_path):
    rgb = _grid_rows([0, 100], [0, 100], [0, 100])
    path = tmp_path / "nan.ti3"
    write_lut(path, rgb, _projector(rgb))
    _edit(path, 3, "SPEC_550", "nan")
    with pytest.raises(MeasurementError, match=r"SAMPLE_ID 4 \(line \d+\), field SPEC_550: .*not a finite"):
        load_lut(path)


def test_negative_radiance_beyond_noise_is_an_error(tmp_path):
    rgb = _grid_rows([0, 100], [0, 100], [0, 100])
    path = tmp_path / "neg.ti3"
    write_lut(path, rgb, _projector(rgb))
    _edit(path, 0, "SPEC_380", "-1e-9")  # within the noise: accepted
    load_lut(path)
    _edit(path, 0, "SPEC_400", "-0.001")
    with pytest.raises(MeasurementError, match=r"SAMPLE_ID 1 .*field SPEC_400: negative radiance"):
        load_lut(path)


def test_xyz_disagreement_is_warned_not_fatal(tmp_path):
    rgb = _grid_rows([0, 50, 100], [0, 100], [0, 100])
    radiance = _projector(rgb)
    true = spectral_to_XYZ(radiance)
    XYZ = true.copy()
    XYZ[[4, 9]] *= 1.05
    path = tmp_path / "xyz.ti3"
    write_lut(path, rgb, radiance, XYZ)
    lut = load_lut(path)
    (warning,) = lut.warnings
    assert "disagree with the spectra at 2 of 12 nodes" in warning
    # ‖ΔXYZ‖ / (Y_n + 0.2 Y_max): the tolerance's own scale, so > 0.01 means out of tolerance
    expected = max(np.linalg.norm(0.05 * true[i]) / (XYZ[i, 1] + 0.2 * XYZ[:, 1].max()) for i in (4, 9))
    assert lut.xyz_agreement == pytest.approx(expected, rel=1e-6)
    np.testing.assert_allclose(lut.XYZ_file[2, 0, 1], XYZ[9], rtol=1e-7)


@pytest.mark.parametrize(
    "r, g, message",
    [
        ([0, 50], [0, 100], "RGB_R grid (0, 50 %) has no 100 % node"),
        ([20, 100], [0, 100], "RGB_R grid (20, 100 %) has no 0 % node"),
        ([0, 100], [0], "RGB_G takes only the value 0 %"),
    ],
)
def test_grid_must_span_0_to_100_with_two_nodes(tmp_path, r, g, message):
    rgb = _grid_rows(r, g, [0, 100])
    path = tmp_path / "grid.ti3"
    write_lut(path, rgb, _projector(rgb))
    with pytest.raises(MeasurementError, match=re.escape(message)):
        load_lut(path)


def test_float_noise_in_percent_is_merged(tmp_path):
    rgb = _grid_rows([0, 100 / 3, 100], [0, 100], [0, 100])
    rgb[::2, 0] += 1e-10 * (rgb[::2, 0] > 0.2) * (rgb[::2, 0] < 0.9)  # another writer's rounding
    path = tmp_path / "noise.ti3"
    write_lut(path, rgb, _projector(rgb))
    lut = load_lut(path)
    assert lut.shape == (3, 2, 2)
    np.testing.assert_allclose(lut.nodes[0], [0, 1 / 3, 1], rtol=1e-9)


def test_file_errors(tmp_path):
    rgb = _grid_rows([0, 100], [0, 100], [0, 100])
    path = tmp_path / "e.ti3"
    write_lut(path, rgb, _projector(rgb), keywords={"MEASUREMENT_PIXEL": "700"})
    with pytest.raises(MeasurementError, match='MEASUREMENT_PIXEL.*expected two numbers "u v"'):
        load_lut(path)
    write_lut(path, rgb, _projector(rgb))
    _edit(path, 2, "RGB_B", "101")
    with pytest.raises(MeasurementError, match=r"SAMPLE_ID 3 .*field RGB_B: drive value 101 outside 0…100"):
        load_lut(path)
    write_cgats(
        path, [CGATSTable("CTI3", {}, ["SAMPLE_ID", "RGB_R", "RGB_G", "RGB_B", "XYZ_Y"], [["1", "0", "0", "0", "1"]])]
    )
    with pytest.raises(MeasurementError, match="no spectra"):
        load_lut(path)
    write_cgats(path, [CGATSTable("CTI3", {}, ["RGB_R", "RGB_G", "RGB_B", "SPEC_380", "SPEC_385"], [])])
    with pytest.raises(MeasurementError, match="no data sets"):
        load_lut(path)
    with pytest.raises(MeasurementError, match="file not found"):
        load_lut(tmp_path / "missing.ti3")
    with pytest.raises(MeasurementError, match=r"radiance has shape \(8, 80\)"):
        write_lut(path, rgb, _projector(rgb)[:, :80])


def test_coarse_spectra_are_resampled(tmp_path):
    rgb = _grid_rows([0, 100], [0, 100], [0, 100])
    coarse = np.arange(380, 781, 50)
    values = _projector(rgb)[:, np.searchsorted(WAVELENGTHS, coarse)]
    fields = ["SAMPLE_ID", "RGB_R", "RGB_G", "RGB_B", *(f"SPEC_{w}" for w in coarse)]
    rows = [
        [str(i + 1), *(f"{100 * x:.4f}" for x in c), *(repr(v) for v in s)] for i, (c, s) in enumerate(zip(rgb, values))
    ]
    path = tmp_path / "coarse.ti3"
    write_cgats(path, [CGATSTable("CTI3", {"SPECTRAL_UNITS": "mW/(m^2 sr nm)"}, fields, rows)])
    lut = load_lut(path)
    assert lut.radiance.shape == (2, 2, 2, 81) and lut.XYZ_file is None and lut.xyz_agreement is None
    at = np.searchsorted(WAVELENGTHS, coarse)
    np.testing.assert_allclose(lut.radiance.reshape(8, 81)[:, at], values * 1e-3, rtol=1e-9)


def test_argyll_normalised_file_is_made_absolute(tmp_path):
    rgb = _grid_rows([0, 100], [0, 100], [0, 100])
    radiance = _projector(rgb)
    XYZ = spectral_to_XYZ(radiance)
    white_Y = XYZ[-1, 1]
    scale = 100.0 / white_Y  # dispread: white Y = 100, spectra in mW scaled alike
    fields = [
        "SAMPLE_ID",
        "RGB_R",
        "RGB_G",
        "RGB_B",
        "XYZ_X",
        "XYZ_Y",
        "XYZ_Z",
        *(f"SPEC_{w}" for w in range(380, 781, 5)),
    ]
    rows = [
        [
            str(i + 1),
            *(f"{100 * x:.5f}" for x in c),
            *(repr(v * scale) for v in xyz),
            *(repr(v * 1000 * scale) for v in s),
        ]
        for i, (c, xyz, s) in enumerate(zip(rgb, XYZ, radiance))
    ]
    keywords = {
        "ORIGINATOR": "Argyll dispread",
        "NORMALIZED_TO_Y_100": "YES",
        "LUMINANCE_XYZ_CDM2": f"{XYZ[-1, 0]:.6f} {white_Y!r} {XYZ[-1, 2]:.6f}",
        "SPECTRAL_BANDS": "81",
        "SPECTRAL_START_NM": "380.000000",
        "SPECTRAL_END_NM": "780.000000",
    }
    cal = CGATSTable("CAL", {"COLOR_REP": "RGB"}, ["RGB_I", "RGB_R", "RGB_G", "RGB_B"], [["0", "0", "0", "0"]])
    path = tmp_path / "argyll.ti3"
    write_cgats(path, [CGATSTable("CTI3", keywords, fields, rows), cal])
    lut = load_lut(path)
    np.testing.assert_allclose(lut.radiance.reshape(8, 81), radiance, rtol=1e-12)
    np.testing.assert_allclose(lut.XYZ_file.reshape(8, 3), XYZ, rtol=1e-12)
    assert lut.warnings == ()
    del keywords["LUMINANCE_XYZ_CDM2"]
    write_cgats(path, [CGATSTable("CTI3", keywords, fields, rows)])
    with pytest.raises(MeasurementError, match="LUMINANCE_XYZ_CDM2"):
        load_lut(path)


def test_readings_off_the_grid_are_kept_apart(tmp_path):
    rgb = _grid_rows()
    extra = np.array([[0.25, 0.0, 0.0], [0.4, 0.6, 0.2], [0.4, 0.6, 0.2]])
    repeats = np.repeat(rgb[-1:], 5, axis=0)  # white read 5 more times must not make other nodes look extra
    rows = np.concatenate([rgb, extra, repeats])
    path = tmp_path / "extra.ti3"
    write_lut(path, rows, _projector(rows))
    lut = load_lut(path)
    assert [n.size for n in lut.nodes] == [7, 3, 2] and lut.repeats[-1, -1, -1] == 6
    np.testing.assert_allclose(lut.extra_rgb, extra)
    np.testing.assert_allclose(lut.extra_radiance, _projector(extra), rtol=1e-7)
    assert any("3 readings off the 7 × 3 × 2 grid" in w for w in lut.warnings)
