"""Importers: ArgyllCMS .ti3, CGATS and CSV spectra, CxF3; clear errors for what they cannot read."""

import itertools

import numpy as np
import pytest

from colorstation.errors import ColorstationError, MeasurementError, SpectrumError
from colorstation.io.cxf import read_cxf
from colorstation.io.read import convert_lut, import_file, import_spectra, read_csv_spectra
from colorstation.io.ti3 import load_lut

BANDS = np.arange(380, 781, 10)


def _argyll_ti3(path, spectra=True, y_white=47.5):
    """A dispread-style file: white normalised to Y = 100, spectra in mW scaled alike."""
    fields = "SAMPLE_ID RGB_R RGB_G RGB_B XYZ_X XYZ_Y XYZ_Z" + ("".join(f" SPEC_{w}" for w in BANDS) if spectra else "")
    rows = []
    for i, (r, g, b) in enumerate(itertools.product((0, 100), repeat=3)):
        spec = (
            0.5
            + r * 0.05 * np.exp(-(((BANDS - 610) / 30.0) ** 2))
            + g * 0.05 * np.exp(-(((BANDS - 540) / 30.0) ** 2))
            + b * 0.05 * np.exp(-(((BANDS - 460) / 30.0) ** 2))
        )
        row = [i + 1, r, g, b, 0.0, 0.0, 0.0]
        rows.append(" ".join(str(x) for x in row) + ("".join(f" {v:.6g}" for v in spec) if spectra else ""))
    text = (
        f"""CTI3

DESCRIPTOR "Argyll Calibration Target chart information 3"
ORIGINATOR "Argyll dispread"
CREATED "Tue Mar 04 10:12:00 2025"
DEVICE_CLASS "DISPLAY"
COLOR_REP "RGB_XYZ"
TARGET_INSTRUMENT "JETI specbos"
SPECTRAL_BANDS "{BANDS.size}"
SPECTRAL_START_NM "380.000000"
SPECTRAL_END_NM "780.000000"
LUMINANCE_XYZ_CDM2 "45.120000 {y_white:f} 51.030000"
NORMALIZED_TO_Y_100 "YES"

NUMBER_OF_FIELDS {len(fields.split())}
BEGIN_DATA_FORMAT
{fields}
END_DATA_FORMAT

NUMBER_OF_SETS {len(rows)}
BEGIN_DATA
"""
        + "\n".join(rows)
        + "\nEND_DATA\n"
    )
    path.write_text(text)
    return path


def test_argyll_ti3_converts_to_absolute_contract_file(tmp_path):
    source = _argyll_ti3(tmp_path / "argyll.ti3")
    out = tmp_path / "lut.ti3"
    lut = convert_lut(source, out)
    back = load_lut(out)
    assert back.radiance.shape == (2, 2, 2, 81)
    assert back.keywords["TARGET_INSTRUMENT"] == "JETI specbos"
    # black node: 0.5 (Y=100 scale, mW) × 47.5/100 → W: 0.5 × 0.475 × 1e-3
    np.testing.assert_allclose(back.radiance[0, 0, 0], 0.5 * 0.475e-3, rtol=1e-6)
    np.testing.assert_allclose(back.radiance, lut.radiance, rtol=1e-7)


def test_argyll_ti3_without_spectra_says_dispread_s(tmp_path):
    with pytest.raises(MeasurementError, match="dispread -s"):
        convert_lut(_argyll_ti3(tmp_path / "x.ti3", spectra=False), tmp_path / "o.ti3")


def test_csv_spectra_with_several_columns(tmp_path):
    path = tmp_path / "paints.csv"
    path.write_text("wavelength_nm,red,blue\n400,0.1,0.8\n500,0.2,0.5\n600,0.7,0.1\n")
    spectra = read_csv_spectra(path)
    assert [name for name, _ in spectra] == ["red", "blue"]
    np.testing.assert_array_equal(spectra[1][1].values, [0.8, 0.5, 0.1])


def _refused(reader, path, text, match):
    """``reader`` refuses the file ``path`` holding ``text`` with a SpectrumError matching ``match``."""
    path.write_text(text)
    with pytest.raises(SpectrumError, match=match):
        reader(path)


@pytest.mark.parametrize(
    "text, match",
    [
        ("nm;value\n400;1\n", "header"),
        ("wavelength_nm,a\n400,x\n", "not a number"),
        ("wavelength_nm,a,b\n400,1\n", "columns"),
        ("wavelength_nm,a\n500,1\n400,2\n", "increasing"),
    ],
)
def test_csv_errors_name_the_problem(tmp_path, text, match):
    _refused(read_csv_spectra, tmp_path / "bad.csv", text, match)


def test_cgats_spectra_are_named_by_sample_name(tmp_path):
    path = tmp_path / "paints.cgats"
    path.write_text(
        'CGATS.17\nSPECTRAL_BANDS "3"\nSPECTRAL_START_NM "400"\nSPECTRAL_END_NM "600"\n'
        "BEGIN_DATA_FORMAT\nSAMPLE_ID SAMPLE_NAME SPEC_400 SPEC_500 SPEC_600\nEND_DATA_FORMAT\n"
        'BEGIN_DATA\n1 "Sand" 0.3 0.4 0.5\n2 "Graphite" 0.05 0.05 0.06\nEND_DATA\n'
    )
    spectra, warnings = import_spectra(path)
    assert [n for n, _ in spectra] == ["Sand", "Graphite"] and warnings == []
    np.testing.assert_array_equal(spectra[0][1].wavelength_nm, [400, 500, 600])


CXF = """<?xml version="1.0" encoding="UTF-8"?>
<cc:CxF xmlns:cc="http://colorexchangeformat.com/CxF3-core">
  <cc:FileInformation><cc:Creator>station</cc:Creator></cc:FileInformation>
  <cc:Resources>
    <cc:ObjectCollection>
      <cc:Object ObjectType="Standard" Name="ScreenPaint-A" Id="o1">
        <cc:ColorValues>
          <cc:ReflectanceSpectrum ColorSpecification="cs1" StartWL="380">{values}</cc:ReflectanceSpectrum>
        </cc:ColorValues>
      </cc:Object>
      <cc:Object ObjectType="Standard" Name="LabOnly" Id="o2">
        <cc:ColorValues><cc:ColorCIELab ColorSpecification="cs1"><cc:L>50</cc:L></cc:ColorCIELab></cc:ColorValues>
      </cc:Object>
    </cc:ObjectCollection>
    <cc:ColorSpecificationCollection>
      <cc:ColorSpecification Id="cs1">
        <cc:MeasurementSpec>
          <cc:MeasurementType>Spectrum_Reflectance</cc:MeasurementType>
          <cc:WavelengthRange StartWL="380" Increment="10"/>
        </cc:MeasurementSpec>
      </cc:ColorSpecification>
    </cc:ColorSpecificationCollection>
  </cc:Resources>
</cc:CxF>
"""


def test_cxf3_reflectance_spectra(tmp_path):
    path = tmp_path / "paint.cxf"
    path.write_text(CXF.format(values="0.80 0.81 0.82 0.82 0.83"))
    cxf = read_cxf(path)
    (sample,) = cxf.samples
    assert sample.name == "ScreenPaint-A" and sample.measurement_type == "Spectrum_Reflectance"
    np.testing.assert_array_equal(sample.spectrum.wavelength_nm, [380, 390, 400, 410, 420])
    np.testing.assert_array_equal(sample.spectrum.values, [0.80, 0.81, 0.82, 0.82, 0.83])
    assert sample.spectrum.kind == "reflectance"
    assert any("LabOnly" in w for w in cxf.warnings)


def test_cxf3_percent_values_are_rescaled_with_a_warning(tmp_path):
    path = tmp_path / "paint.cxf"
    path.write_text(CXF.format(values="80 81 82 82 83"))
    cxf = read_cxf(path)
    np.testing.assert_allclose(cxf.samples[0].spectrum.values, [0.80, 0.81, 0.82, 0.82, 0.83])
    assert any("percent" in w for w in cxf.warnings)


@pytest.mark.parametrize(
    "text, match",
    [
        ("<not xml", "not well-formed"),
        ('<CxF xmlns="http://colorexchangeformat.com/v2"/>', "CxF2"),
        ("<root/>", "root element"),
        (CXF.format(values="0.1 zz 0.3"), "non-number"),
        (
            CXF.format(values="0.5").replace('ColorSpecification="cs1" StartWL', 'ColorSpecification="nope" StartWL'),
            "not defined",
        ),
        (
            CXF.format(values="0.5 0.6")
            .replace("<cc:ReflectanceSpectrum", "<cc:Other")
            .replace("</cc:ReflectanceSpectrum>", "</cc:Other>"),
            "no spectra: no object has a ReflectanceSpectrum",
        ),
    ],
)
def test_cxf_errors_are_clear(tmp_path, text, match):
    _refused(read_cxf, tmp_path / "bad.cxf", text, match)


def test_import_file_writes_spectrum_csvs_and_luts(tmp_path):
    cxf = tmp_path / "paint.cxf"
    cxf.write_text(CXF.format(values="0.80 0.81 0.82 0.82 0.83"))
    lines = import_file(cxf, tmp_path / "out")
    assert lines[0].endswith("ScreenPaint-A.csv")
    from colorstation.io.spectrum_files import read_spectrum_csv

    assert read_spectrum_csv(tmp_path / "out" / "ScreenPaint-A.csv").values[-1] == 0.83
    lines = import_file(_argyll_ti3(tmp_path / "a.ti3"), tmp_path / "lut.ti3")
    assert "2×2×2 nodes" in lines[0]
    with pytest.raises(ColorstationError, match="unknown file type"):
        (tmp_path / "x.bin").write_bytes(b"\x00\x01")
        import_spectra(tmp_path / "x.bin")
    with pytest.raises(SpectrumError, match="not found"):
        import_spectra(tmp_path / "missing.cxf")


def test_measure_import_cli(tmp_path, capsys):
    from colorstation.cli import main

    cxf = tmp_path / "paint.cxf"
    cxf.write_text(CXF.format(values="0.80 0.81 0.82 0.82 0.83"))
    assert main(["measure", "import", str(cxf), "--out", str(tmp_path / "o")]) == 0
    assert "ScreenPaint-A.csv" in capsys.readouterr().out
    assert main(["measure", "import", str(tmp_path / "none.cxf"), "--out", str(tmp_path / "o")]) == 2
    assert "file not found" in capsys.readouterr().err
