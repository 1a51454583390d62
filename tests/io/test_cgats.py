"""CGATS.17 / .ti3 reader and writer: round trips, ArgyllCMS files, errors."""

from __future__ import annotations

import numpy as np
import pytest

from colorstation.errors import CGATSError, SpectrumError
from colorstation.io.cgats import CGATSTable, parse_cgats, read_cgats
from colorstation.io.cgats_spectra import read_spectrum_cgats, table_spectra
from colorstation.io.cgats_write import format_cgats, write_cgats
from colorstation.io.spectrum_files import read_spectrum

# Reconstructed dispread output (reference/instruments.md §4.2) plus the CAL table
# Argyll appends, with comments, tabs and the padded type line.
ARGYLL_TI3 = """CTI3

DESCRIPTOR "Argyll Calibration Target chart information 3"
ORIGINATOR "Argyll dispread"
CREATED "Tue Mar 04 10:12:00 2025"
DEVICE_CLASS "DISPLAY"
COLOR_REP "RGB_XYZ"
TARGET_INSTRUMENT "JETI specbos"   # the instrument used
SPECTRAL_BANDS "5"
SPECTRAL_START_NM "380.000000"
SPECTRAL_END_NM "780.000000"
LUMINANCE_XYZ_CDM2 "45.120000 47.500000 51.030000"
NORMALIZED_TO_Y_100 "YES"
VIDEO_LUT_CALIBRATION_POSSIBLE "YES"

NUMBER_OF_FIELDS 12
BEGIN_DATA_FORMAT
SAMPLE_ID RGB_R RGB_G RGB_B XYZ_X XYZ_Y XYZ_Z SPEC_380 SPEC_480 SPEC_580 SPEC_680 SPEC_780
END_DATA_FORMAT

NUMBER_OF_SETS 3
BEGIN_DATA
1 100.000 100.000 100.000 94.9895 100.000 107.432 0.81 12.4 14.9 8.20 0.11
2\t100.000\t0.00000\t0.00000 41.2300 21.2600 1.93200 0.02 0.05 3.10 9.80 0.09
# black patch
3 0.00000 0.00000 0.00000 0.25000 0.26000 0.30100 0.01 0.02 0.02 0.02 0.01
END_DATA

CAL

KEYWORD "DEVICE_CLASS"
DEVICE_CLASS "DISPLAY"
COLOR_REP "RGB"

NUMBER_OF_FIELDS 4
BEGIN_DATA_FORMAT
RGB_I RGB_R RGB_G RGB_B
END_DATA_FORMAT

NUMBER_OF_SETS 2
BEGIN_DATA
0.00000 0.00000 0.00000 0.00000
1.00000 1.00000 1.00000 1.00000
END_DATA
"""

GOOD = """CGATS.17
NUMBER_OF_FIELDS 3
BEGIN_DATA_FORMAT
SAMPLE_ID XYZ_X XYZ_Y
END_DATA_FORMAT
NUMBER_OF_SETS 2
BEGIN_DATA
1 0.5 0.6
2 0.7 0.8
END_DATA
"""


def _tables():
    return [
        CGATSTable(
            "CTI3",
            {"DESCRIPTOR": 'a "quoted" text with  spaces', "EMPTY": "", "NUMBER": "12", "HASH": "no # comment"},
            ["SAMPLE_ID", "SAMPLE_LOC", "RGB_R"],
            [["1", "A 1", "0.0000"], ["2", "", "100.0000"], ["3", "END_DATA", "1e-5"], ["4", "it's", "nan"]],
        ),
        CGATSTable("CAL", {"COLOR_REP": "RGB"}, ["RGB_I", "RGB_R"], [["0", "0"], ["1", "1"]]),
    ]


def test_format_parse_round_trip_several_tables():
    tables = _tables()
    text = format_cgats(tables)
    assert parse_cgats(text) == tables
    assert parse_cgats(text.replace("\n", "\r\n")) == tables
    assert parse_cgats(text.replace("\n", "\r")) == tables


def test_argyll_ti3_two_tables_and_comments():
    main, cal = parse_cgats(ARGYLL_TI3, "argyll.ti3")
    assert main.file_type == "CTI3" and cal.file_type == "CAL"
    assert main.keywords["TARGET_INSTRUMENT"] == "JETI specbos"
    assert main.keywords["LUMINANCE_XYZ_CDM2"] == "45.120000 47.500000 51.030000"
    assert len(main.fields) == 12 and main.has("spec_580") and not main.has("RGB_I")
    np.testing.assert_array_equal(main.column("XYZ_Y"), [100.0, 21.26, 0.26])
    np.testing.assert_array_equal(main.column("RGB_R"), [100.0, 100.0, 0.0])
    assert main.lines == [23, 24, 26]
    assert cal.keywords == {"DEVICE_CLASS": "DISPLAY", "COLOR_REP": "RGB"}
    assert cal.fields == ["RGB_I", "RGB_R", "RGB_G", "RGB_B"]
    np.testing.assert_array_equal(cal.columns(["RGB_I", "RGB_B"]), [[0, 0], [1, 1]])


def test_keyword_names_case_insensitive_and_bare_values():
    text = "CGATS.17\nkeyword \"MY_KEY\"\nmy_key 12.5\nOriginator 'single quoted'\n" + GOOD.split("\n", 1)[1]
    (table,) = parse_cgats(text)
    assert table.keywords == {"MY_KEY": "12.5", "ORIGINATOR": "single quoted"}


def test_table_spectra_uses_band_keywords_for_exact_wavelengths():
    table = CGATSTable(
        "CTI3",
        {"SPECTRAL_BANDS": "3", "SPECTRAL_START_NM": "380", "SPECTRAL_END_NM": "386.666667", "SPECTRAL_NORM": "2"},
        ["SAMPLE_ID", "SPEC_383", "SPEC_380", "SPEC_387"],
        [["1", "4", "2", "6"]],
    )
    names, wavelength, values = table_spectra(table)
    assert names == ["SPEC_380", "SPEC_383", "SPEC_387"]
    np.testing.assert_allclose(wavelength, [380, 383.3333335, 386.666667])
    np.testing.assert_array_equal(values, [[1.0, 2.0, 3.0]])
    table.keywords["SPECTRAL_BANDS"] = "4"
    with pytest.raises(CGATSError, match="SPECTRAL_BANDS is 4 but the table has 3"):
        table_spectra(table)


@pytest.mark.parametrize(
    "text, fragments",
    [
        (GOOD.replace("2 0.7 0.8", "2 0.7"), ["line 9", "2 values", "expected 3 values"]),
        (GOOD.replace("NUMBER_OF_SETS 2", "NUMBER_OF_SETS 3"), ["line 6", "NUMBER_OF_SETS is 3", "2 sets"]),
        (GOOD.replace("END_DATA\n", ""), ["file ends inside the data", "END_DATA"]),
        (GOOD.replace("END_DATA_FORMAT\n", ""), ["line 5", "NUMBER_OF_SETS inside the data format"]),
        (GOOD.replace("CGATS.17\n", ""), ["line 1", "file-type line"]),
        (GOOD.replace("CGATS.17\n", 'CGATS.17\nDESCRIPTOR "open\n'), ["line 2", "unterminated string"]),
        (GOOD.replace("CGATS.17\n", 'ORIGINATOR "x"\n'), ["line 1", "file-type line", "ORIGINATOR"]),
        (GOOD.replace("CGATS.17\n", "NUMBER_OF_SETS 2\n"), ["line 1", "file-type line"]),
        (GOOD.replace("BEGIN_DATA_FORMAT", "BEGIN_DATA").replace("END_DATA_FORMAT\n", ""), ["BEGIN_DATA before"]),
        (GOOD.replace("NUMBER_OF_SETS 2", "NUMBER_OF_SETS two"), ["line 6", "NUMBER_OF_SETS needs one count"]),
        (GOOD.replace("2 0.7 0.8", "2 0.7 0.8 9"), ["line 9", "4 values", "not a whole number of sets"]),
        (GOOD.split("BEGIN_DATA\n")[0], ["ends before its data"]),
        ("", ["file is empty"]),
    ],
)
def test_parse_errors_name_file_line_and_expectation(text, fragments):
    with pytest.raises(CGATSError) as info:
        parse_cgats(text, "bad.ti3")
    message = str(info.value)
    assert message.startswith("bad.ti3")
    for fragment in fragments:
        assert fragment in message


def test_column_errors_name_the_field_and_line():
    (table,) = parse_cgats(GOOD.replace("2 0.7 0.8", "2 0.7 abc"), "x.ti3")
    with pytest.raises(CGATSError, match=r"x\.ti3: field XYZ_Y, line 9: 'abc' is not a number"):
        table.column("XYZ_Y")
    np.testing.assert_array_equal(table.column("XYZ_X"), [0.5, 0.7])
    with pytest.raises(CGATSError, match="no field XYZ_Z"):
        table.column("XYZ_Z")


def test_read_missing_binary_and_latin1_files(tmp_path):
    with pytest.raises(CGATSError, match="file not found"):
        read_cgats(tmp_path / "missing.ti3")
    binary = tmp_path / "image.ti3"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    with pytest.raises(CGATSError, match="not a text file"):
        read_cgats(binary)
    latin = tmp_path / "latin.ti3"
    latin.write_bytes(GOOD.replace("CGATS.17\n", 'CGATS.17\nDESCRIPTOR "Farbmuster Tür"\n').encode("latin-1"))
    assert read_cgats(latin)[0].keywords["DESCRIPTOR"] == "Farbmuster Tür"


def test_write_is_atomic_and_reads_back(tmp_path):
    path = tmp_path / "lut.ti3"
    write_cgats(path, _tables())
    assert read_cgats(path) == _tables()
    before = path.read_text()
    bad = CGATSTable("CTI3", {}, ["A", "B"], [["1"]])
    with pytest.raises(CGATSError, match="data set 1 has 1 values"):
        write_cgats(path, [bad])
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["lut.ti3"]
    with pytest.raises(CGATSError, match="cannot write"):
        write_cgats(tmp_path / "no" / "such.ti3", _tables())


def test_format_rejects_invalid_names_and_line_breaks():
    with pytest.raises(CGATSError, match="not a valid CGATS name"):
        format_cgats([CGATSTable("CTI3", {"BAD KEY": "x"}, ["A"], [])])
    with pytest.raises(CGATSError, match="line break"):
        format_cgats([CGATSTable("CTI3", {"KEY": "two\nlines"}, ["A"], [])])


def test_read_spectrum_cgats_first_set_with_norm(tmp_path):
    path = tmp_path / "tile.sp"
    table = CGATSTable(
        "SPECT",
        {"SPECTRAL_NORM": "100.0"},
        ["SAMPLE_ID", *(f"nm{w}" for w in range(380, 781, 50))],
        [["1", *(str(50 + i) for i in range(9))], ["2", *["0"] * 9]],
    )
    write_cgats(path, [table])
    spectrum = read_spectrum(path, "reflectance")
    np.testing.assert_array_equal(spectrum.wavelength_nm, np.arange(380, 781, 50))
    np.testing.assert_allclose(spectrum.values, np.arange(50, 59) / 100.0)
    assert spectrum.kind == "reflectance" and spectrum.source == str(path)


def test_read_spectrum_cgats_errors(tmp_path):
    path = tmp_path / "nospec.ti3"
    path.write_text(GOOD)
    with pytest.raises(SpectrumError, match="no table has spectral fields"):
        read_spectrum_cgats(path)
    nan = tmp_path / "nan.sp"
    write_cgats(nan, [CGATSTable("SPECT", {}, ["SPEC_380", "SPEC_480", "SPEC_580"], [["1", "nan", "2"]])])
    with pytest.raises(SpectrumError, match="480 nm is not a finite number"):
        read_spectrum_cgats(nan)
