"""Files as DisplayCAL, ArgyllCMS and X-Rite write them (tests/io/data): Argyll's reading rules and routing."""

from pathlib import Path

import numpy as np
import pytest

from colorstation.errors import CGATSError, ColorstationError, MeasurementError
from colorstation.io.cgats import parse_cgats, read_cgats
from colorstation.io.read import import_file
from colorstation.io.spectrum_files import read_spectrum_csv
from colorstation.io.ti3 import load_lut

DATA = Path(__file__).resolve().parent / "data"


def test_displaycal_ti3_keywords_blocks_and_cal_table():
    main, cal = read_cgats(DATA / "displaycal_colorimeter.ti3")
    assert main.file_type == "CTI3" and cal.file_type == "CAL"
    assert main.keywords["3DLUT_SOURCE_PROFILE"] == "ref/Rec709.icm"  # a keyword name may start with a digit
    assert main.keywords["APPROX_WHITE_POINT"] == "95.045600 100.000000 108.905800"  # value on the next line
    assert main.keywords["ARGYLL_COLPROF_ARGS"].startswith('-qh -bn -aX -C "Created with DisplayCAL')
    assert cal.keywords["ARGYLL_DISPCAL_ARGS"].endswith("-k0 -A4.0")
    assert "KEYWORD" not in main.keywords and "RGB_I" not in cal.keywords
    assert main.fields[-1] == "XYZ_Z" and len(main.rows) == 8
    assert cal.fields == ["RGB_I", "RGB_R", "RGB_G", "RGB_B"] and len(cal.rows) == 5


def test_displaycal_xyz_only_gets_the_no_spectra_refusal(tmp_path):
    with pytest.raises(MeasurementError) as info:
        import_file(DATA / "displaycal_colorimeter.ti3", tmp_path / "lut.ti3")
    message = str(info.value)
    assert "no spectra" in message and "XYZ" in message
    assert "dispread -s" in message and "on-object" in message


def test_xrite_lab_only_file_with_date_type_line_gets_the_no_spectra_refusal(tmp_path):
    (table,) = read_cgats(DATA / "xrite_colorchecker_lab.txt")
    assert table.file_type == "Date:" and table.keywords["LGOROWLENGTH"] == "6"
    with pytest.raises(ColorstationError, match="no spectra: the file holds Lab readings"):
        import_file(DATA / "xrite_colorchecker_lab.txt", tmp_path / "out")


def test_unparseable_file_without_spectral_fields_is_refused_for_its_missing_spectra(tmp_path):
    path = tmp_path / "colors.txt"  # 3DLUTCreator: no type line, which Argyll refuses
    path.write_text("NUMBER_OF_SETS\t2\nBEGIN_DATA_FORMAT\nSampleID\tRGB_R\tLAB_L\nEND_DATA_FORMAT\n")
    with pytest.raises(ColorstationError) as info:
        import_file(path, tmp_path / "out")
    assert "no spectra" in str(info.value) and "line 1" in str(info.value)


def test_xrite_reflectance_with_255_rgb_columns_is_spectra_not_a_lut(tmp_path):
    import colour

    source = DATA / "xrite_spectrolino_lgorowlength.txt"
    (table,) = read_cgats(source)
    assert table.file_type == "LGOROWLENGTH"  # an unknown first token is the type line
    lines = import_file(source, tmp_path / "out")
    assert len(lines) == 6 and not any(line.startswith("warning") for line in lines)
    expected = colour.read_sds_from_xrite_file(source)
    for name, sd in expected.items():
        ours = read_spectrum_csv(tmp_path / "out" / f"{name}.csv")
        np.testing.assert_allclose(ours.wavelength_nm, sd.wavelengths)
        np.testing.assert_allclose(ours.values, sd.values, rtol=1e-12)


def test_second_table_from_number_of_sets_inherits_type_keywords_and_fields(tmp_path):
    first, second = read_cgats(DATA / "argyll_two_tables_inherited.cie")
    assert second.file_type == first.file_type == "CGATS.17"
    assert second.fields == first.fields and second.keywords == first.keywords
    assert first.keywords["DESCRIPTOR"] == "Door paint, batch #12"  # '#' inside quotes is text
    assert [r[1] for r in first.rows + second.rows] == ["Door red", "Door red, second coat", "Sill grey"]
    lines = import_file(DATA / "argyll_two_tables_inherited.cie", tmp_path / "out")
    assert [Path(line).name for line in lines] == ["Door_red.csv", "Door_red_second_coat.csv", "Sill_grey.csv"]
    grey = read_spectrum_csv(tmp_path / "out" / "Sill_grey.csv")
    assert grey.values[0] == pytest.approx(0.34)


def test_dispread_spectral_grid_with_wrapped_sets_imports_as_a_lut(tmp_path):
    lines = import_file(DATA / "dispread_spectral_grid.ti3", tmp_path)  # an existing directory as --out
    assert "2×2×2 nodes" in lines[0]
    lut = load_lut(tmp_path / "dispread_spectral_grid.ti3")
    assert lut.radiance.shape == (2, 2, 2, 81)
    (table,) = read_cgats(DATA / "dispread_spectral_grid.ti3")
    assert len(table.rows) == 8 and table.lines[:2] == [37, 39]  # each set spans two lines


def test_display_spectra_that_are_no_grid_import_one_per_patch_with_a_warning(tmp_path):
    lines = import_file(DATA / "displaycal_spectral_patches.ti3", tmp_path / "out")
    assert len([line for line in lines if line.endswith(".csv")]) == 6
    assert any(line.startswith("warning: not a spectral LUT") for line in lines)
    with pytest.raises(ColorstationError, match="not a spectral LUT"):
        import_file(DATA / "displaycal_spectral_patches.ti3", tmp_path / "lut.ti3")


ARGYLL_ACCEPTS = [
    ("CGATS.17 padded   extra words\nNUMBER_OF_FIELDS 9\n", "type line with words after it, wrong field count"),
    ('CGATS.17\nDESCRIPTOR two words\nKEYWORD\n"MY"\n', "extra words ignored; a declaration on two lines"),
    ("CGATS.17\nORIGINATOR\n\n  'spaced out'  # comment\n", "value two lines further down, single quotes"),
]


@pytest.mark.parametrize("head, why", ARGYLL_ACCEPTS, ids=[w for _, w in ARGYLL_ACCEPTS])
def test_what_argyll_reads_is_read(head, why):
    body = "BEGIN_DATA_FORMAT\nSAMPLE_ID 1ST_FIELD\nEND_DATA_FORMAT\nNUMBER_OF_SETS 2\nBEGIN_DATA\n1 2\n3 4 END_DATA\n"
    (table,) = parse_cgats(head + body, "x.cgats")
    assert table.fields == ["SAMPLE_ID", "1ST_FIELD"] and table.rows == [["1", "2"], ["3", "4"]]
    assert table.keywords.get("DESCRIPTOR", "two") == "two"
    assert table.keywords.get("ORIGINATOR", "spaced out") == "spaced out"


def test_a_string_may_run_over_lines_but_not_past_the_end():
    text = 'CTI3\nDESCRIPTOR "two\nlines"\nBEGIN_DATA_FORMAT\nA\nEND_DATA_FORMAT\nBEGIN_DATA\n1\nEND_DATA'
    (table,) = parse_cgats(text)
    assert table.keywords["DESCRIPTOR"] == "two\nlines" and table.lines == [8]
    with pytest.raises(CGATSError, match=r"x: line 2: unterminated string"):
        parse_cgats('CTI3\nDESCRIPTOR "open\nBEGIN_DATA_FORMAT\nA\nEND_DATA_FORMAT\n', "x")


CXF_MIXED = """<?xml version="1.0" encoding="UTF-8"?>
<cc:CxF xmlns:cc="http://colorexchangeformat.com/CxF3-core">
  <cc:Resources>
    <cc:ObjectCollection>
      <cc:Object ObjectType="Target" Name="Good paint" Id="o1"><cc:ColorValues>
        <cc:ReflectanceSpectrum ColorSpecification="cs1">0.10 0.20 0.30 0.40</cc:ReflectanceSpectrum>
      </cc:ColorValues></cc:Object>
      <cc:Object ObjectType="Target" Name="Smudged" Id="o2"><cc:ColorValues>
        <cc:ReflectanceSpectrum ColorSpecification="cs1">0.10 n/a 0.30 0.40</cc:ReflectanceSpectrum>
      </cc:ColorValues></cc:Object>
      <cc:Object ObjectType="Target" Name="Orphan" Id="o3"><cc:ColorValues>
        <cc:ReflectanceSpectrum ColorSpecification="gone">0.10 0.20 0.30 0.40</cc:ReflectanceSpectrum>
      </cc:ColorValues></cc:Object>
      <cc:Object ObjectType="Target" Name="Bad range" Id="o4"><cc:ColorValues>
        <cc:ReflectanceSpectrum ColorSpecification="cs2">0.10 0.20 0.30 0.40</cc:ReflectanceSpectrum>
      </cc:ColorValues></cc:Object>
    </cc:ObjectCollection>
    <cc:ColorSpecificationCollection>
      <cc:ColorSpecification Id="cs1"><cc:MeasurementSpec>
        <cc:MeasurementType>Spectrum_Reflectance</cc:MeasurementType>
        <cc:WavelengthRange StartWL="400" Increment="20"/>
      </cc:MeasurementSpec></cc:ColorSpecification>
      <cc:ColorSpecification Id="cs2"><cc:MeasurementSpec>
        <cc:WavelengthRange StartWL="400" Increment="twenty"/>
      </cc:MeasurementSpec></cc:ColorSpecification>
    </cc:ColorSpecificationCollection>
  </cc:Resources>
</cc:CxF>
"""


def test_cxf_bad_objects_are_skipped_with_warnings_and_the_good_ones_kept(tmp_path):
    from colorstation.io.cxf import read_cxf

    path = tmp_path / "mixed.cxf"
    path.write_text(CXF_MIXED)
    cxf = read_cxf(path)
    assert [s.name for s in cxf.samples] == ["Good paint"]
    np.testing.assert_array_equal(cxf.samples[0].spectrum.wavelength_nm, [400, 420, 440, 460])
    skipped = [w for w in cxf.warnings if w.startswith("skipped")]
    assert len(skipped) == 3
    for name, why in (("Smudged", "non-number"), ("Orphan", "'gone' is not defined"), ("Bad range", "twenty")):
        assert any(name in w and why in w for w in skipped), (name, skipped)
    lines = import_file(path, tmp_path / "out")
    assert lines[0].endswith("Good_paint.csv") and sum(line.startswith("warning: skipped") for line in lines) == 3
