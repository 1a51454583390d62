"""Pure reply parsers: recorded transcripts, the manuals' examples, malformed replies."""

import ast
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest

from colorstation.instruments.base import InstrumentProtocolError, InstrumentReportedError, Reading
from colorstation.instruments.parsers import (
    PR655_STATUS,
    PR670_STATUS,
    KMReply,
    km_check_calculated,
    km_spectrum,
    km_XYZ,
    parse_km_floats,
    parse_km_reply,
    parse_pr_spectrum,
    parse_pr_status,
    parse_pr_units,
    parse_pr_xyz,
    parse_specbos_error,
    parse_specbos_sprad,
    parse_specbos_wave,
    parse_specbos_xyz,
    parse_specbos_Yxy,
    parse_spotread,
    specbos_error_text,
)

TRANSCRIPTS = Path(__file__).resolve().parents[2] / "measurements" / "transcripts"


def exchanges(name):
    """[(sent bytes, received bytes)] of a recorded transcript."""
    rows = []
    for line in (TRANSCRIPTS / name).read_text().splitlines():
        if not line or line.startswith("#"):
            continue
        direction, literal = line.split(" ", 1)
        data = ast.literal_eval(literal)
        if direction == "tx" and (not rows or rows[-1][1]):
            rows.append([data, b""])
        elif direction == "tx":
            rows[-1][0] += data
        else:
            rows[-1][1] += data
    return [(bytes(a), bytes(b)) for a, b in rows]


def test_pr670_transcript():
    talk = dict(exchanges("pr670_sim.txt"))
    spectrum = parse_pr_spectrum(talk[b"M5\r"].decode())
    assert spectrum.status == 0 and spectrum.units == "0"
    assert spectrum.wavelength_nm.size == 201 and spectrum.wavelength_nm[[0, -1]].tolist() == [380, 780]
    lines = talk[b"M5\r"].decode().splitlines()[1:]
    assert [float(line.split(",")[1]) for line in lines] == spectrum.values.tolist()
    status, units, XYZ = parse_pr_xyz(talk[b"D2\r"].decode())
    assert status == 0 and XYZ.tolist() == [103.42, 102.26, 83.17]


def test_pr_manual_examples_four_digit_status_and_three_digit_exponents():
    text = "0000,0,0.000e+000,1.827e-01,5.147e+01\r\n380,1.627e-006\r\n382,9.910e-07\r\n384,0\r\n"
    spectrum = parse_pr_spectrum(text)
    assert spectrum.values.tolist() == [1.627e-06, 9.91e-07, 0.0]
    assert parse_pr_status("-0008") == -8 and parse_pr_status("00000") == 0
    assert parse_pr_spectrum("-0008\r\n").wavelength_nm.size == 0
    # drivers disagree on how many lines precede the header; the header is found wherever it is
    assert parse_pr_spectrum("REMOTE MODE\r\n" + text).wavelength_nm.size == 3


@pytest.mark.parametrize(
    "text", ["", "00000,0,1,2,3\r\n", "ab,c\r\n", "00000,0,1,2,3\r\n390,1\r\n380,2\r\n", "zz,0,1,2,3\r\n380,1\r\n"]
)
def test_pr_malformed(text):
    with pytest.raises(InstrumentProtocolError):
        parse_pr_spectrum(text)


def test_pr_xyz_malformed():
    with pytest.raises(InstrumentProtocolError, match="fields"):
        parse_pr_xyz("00000,0,1,2")
    with pytest.raises(InstrumentProtocolError, match="not a number"):
        parse_pr_xyz("00000,0,1,nan?,2")


def test_cs2000_transcript():
    talk = dict(exchanges("cs2000_sim.txt"))
    blocks = [
        parse_km_floats(parse_km_reply(talk[f"MEDR,1,0,{k}\r\n".encode()].decode(), "MEDR"), "MEDR")
        for k in (1, 2, 3, 4)
    ]
    assert [b.size for b in blocks] == [100, 100, 100, 101]
    wavelength, values = km_spectrum(blocks)
    assert wavelength[[0, -1]].tolist() == [380, 780] and values.size == 401
    XYZ = km_XYZ(parse_km_reply(talk[b"MEDR,2,0,00\r\n"].decode(), "MEDR"))
    assert XYZ[1] > 0
    assert parse_km_reply(talk[b"MEAS,1\r\n"].decode().splitlines()[0], "MEAS").fields == ("0",)


def test_cs2000_codes():
    with pytest.raises(InstrumentReportedError, match="over the measurement range") as info:
        parse_km_reply("ER10\r\n", "MEAS,1")
    assert info.value.code == "ER10"
    with pytest.raises(InstrumentReportedError, match="undocumented"):
        parse_km_reply("ER42", "MEAS,1")
    with pytest.raises(InstrumentProtocolError, match="OK00"):
        parse_km_reply("HELLO", "IDDR")
    with pytest.raises(InstrumentProtocolError, match="100/100/100/101"):
        km_spectrum([np.ones(100), np.ones(99), np.ones(100), np.ones(101)])
    with pytest.raises(InstrumentProtocolError, match="24 values"):
        km_XYZ(KMReply("OK00", ("1", "2")))


def test_specbos_transcript():
    talk = exchanges("specbos_sim.txt")
    sprad = next(rx for tx, rx in talk if tx == b"*fetch:sprad\r")
    assert parse_specbos_sprad(sprad.decode(), 621).size == 621
    xyz = next(rx for tx, rx in talk if tx == b"*fetch:XYZ\r")
    assert parse_specbos_xyz(xyz.decode())[1] > 0
    wave = dict(talk)[b"*para:wavend?\r"]
    assert parse_specbos_wave(wave.decode()) == 1000.0


def test_specbos_replies():
    assert parse_specbos_error("Error Code: 120\r") == 120 and parse_specbos_error("121") == 121
    assert specbos_error_text(120) == "overexposed" and "RAM" in specbos_error_text(210)
    assert parse_specbos_xyz(" X: 1.5 Y: 2 Z: 3e-1\r").tolist() == [1.5, 2.0, 0.3]
    XYZ = parse_specbos_Yxy("Luminance[cd/m^2]: 100\r", "Chrom_x: 0.3127 Chrom_y: 0.3290\r")
    np.testing.assert_allclose(XYZ, [95.0456, 100, 108.9057], rtol=1e-5)
    assert parse_specbos_sprad("1.5\r2.5\r", 2).tolist() == [1.5, 2.5]  # no header tokens
    with pytest.raises(InstrumentProtocolError, match="values after the header"):
        parse_specbos_sprad("a\rb\r1\r", 2)
    assert parse_specbos_sprad("h\rh\r1\r2\r3\r\r", None).tolist() == [1, 2, 3]
    with pytest.raises(InstrumentProtocolError, match="not a number"):
        parse_specbos_sprad("h\rh\r1\rx\r\r", 2)
    with pytest.raises(InstrumentProtocolError):
        parse_specbos_error("Oops")


SPOTREAD = """Place instrument on spot to be measured, and hit [A-Z] to read white and setup FWA compensation
Spectrum from 380.000 to 780.000 nm in 5 steps
1.627, 0.00991, 2.5e-3, 0, 12.3456789
Peak value 12.345679 at (aprox.) 780.0 nm

 Result is XYZ: 95.045600 100.000000 108.905700, Yxy: 100.000000 0.312700 0.329000
"""


def test_spotread_output_in_decimal_watts():
    wavelength, radiance, XYZ = parse_spotread(SPOTREAD)
    assert wavelength.tolist() == [380, 480, 580, 680, 780]
    assert radiance.tolist() == [0.001627, 0.00000991, 0.0000025, 0.0, 0.0123456789]
    assert radiance[0] == float(Decimal("0.001627"))  # not 1.627 / 1000 in binary
    assert XYZ.tolist() == [95.0456, 100.0, 108.9057]


@pytest.mark.parametrize(
    "text, match",
    [
        ("no spectrum here", "no spectrum"),
        (SPOTREAD.replace("0, 12.3456789", "0"), "values"),
        (SPOTREAD.replace("Result is", "Rezult"), "no result line"),
    ],
)
def test_spotread_malformed(text, match):
    with pytest.raises(InstrumentProtocolError, match=match):
        parse_spotread(text)


def test_reading_record_validates_and_round_trips_json():
    r = Reading("pr670", [380.0, 382.0], [1.627e-06, 9.91e-07], [1.0, 2.0, 3.0], integration_time_s=0.5)
    back = Reading.from_json(r.to_json())
    assert back.radiance.tolist() == r.radiance.tolist() and back.integration_time_s == 0.5
    with pytest.raises(InstrumentProtocolError):
        Reading("x", [380.0, 380.0], [1, 2], [0, 0, 0])
    with pytest.raises(InstrumentProtocolError):
        Reading("x", [380.0, 390.0], [1, np.nan], [0, 0, 0])
    with pytest.raises(InstrumentProtocolError, match="incomplete"):
        Reading.from_json({"model": "x"})
    assert not r.radiance.flags.writeable


def test_pr655_sync_failure_transcript_and_the_four_digit_units_field():
    talk = exchanges("pr655_sync_failure.txt")
    assert [sent for sent, _ in talk] == [b"PHOTO", b"M5\r", b"SS0\r", b"M5\r", b"D2\r"]
    first = parse_pr_spectrum(talk[1][1].decode())
    assert first.status == -8 and first.status in PR655_STATUS.sync_failure and first.wavelength_nm.size == 0
    assert -8 in PR670_STATUS.too_dark  # the same code means too little light on a PR-670
    second = parse_pr_spectrum(talk[3][1].decode())
    assert second.status == 0 and parse_pr_units(second.units) == 0 and second.wavelength_nm.size == 101
    status, units, XYZ = parse_pr_xyz(talk[4][1].decode())
    assert (status, units) == (0, 0) and XYZ.tolist() == [103.41, 102.26, 83.169]
    with pytest.raises(InstrumentProtocolError, match="units code"):
        parse_pr_units("cd")


def test_cs2000_calculation_error_transcript_is_refused():
    talk = exchanges("cs2000_calculation_error.txt")
    blocks = [
        parse_km_floats(parse_km_reply(reply.decode(), sent.decode().strip()), sent.decode().strip())
        for sent, reply in talk
        if sent.startswith(b"MEDR,1,0,")
    ]
    wavelength_nm, radiance = km_spectrum(blocks)
    assert radiance[200] == -9.9999e9  # block 3 starts at 580 nm
    XYZ = km_XYZ(parse_km_reply(dict(talk)[b"MEDR,2,0,00\r\n"].decode(), "MEDR,2,0,00"))
    with pytest.raises(InstrumentReportedError, match="calculation error") as info:
        km_check_calculated(wavelength_nm, radiance, XYZ)
    assert info.value.code == "calculation error"
    radiance[200] = radiance[199]
    km_check_calculated(wavelength_nm, radiance, XYZ)  # the same reading without the error value passes
    with pytest.raises(InstrumentReportedError, match="firmware 1.01"):
        km_check_calculated(wavelength_nm, radiance, np.zeros(3))
