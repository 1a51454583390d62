"""Pure parsers of instrument replies: text in, typed values out, no I/O.

One section per protocol (facts and sources: shared/reference/instruments.md
§1–4). Numbers are parsed with ``float`` on the exact characters sent, so a
value keeps every digit the instrument printed; the one unit conversion
(spotread's mW → W) is done in decimal arithmetic for the same reason.
Every malformed reply raises :class:`InstrumentProtocolError` saying what
was expected, and every error code raises :class:`InstrumentReportedError`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation

import numpy as np

from colorstation.errors import InstrumentProtocolError, InstrumentReportedError

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def _float(token: str, what: str) -> float:
    try:
        value = float(token.strip())
    except ValueError:
        raise InstrumentProtocolError(
            f"{what}: {token.strip()[:40]!r} is not a number", expected="a decimal number"
        ) from None
    if not np.isfinite(value):
        raise InstrumentProtocolError(f"{what}: {token.strip()!r} is not finite", expected="a finite number")
    return value


def _check_grid(wavelength_nm: np.ndarray, what: str) -> None:
    if wavelength_nm.size < 2 or np.any(np.diff(wavelength_nm) <= 0):
        raise InstrumentProtocolError(
            f"{what}: wavelengths are missing or not increasing", expected="one line per wavelength, increasing"
        )


# -- Photo Research PR-655 / PR-670 (§1.2) ------------------------------------------------
@dataclass(frozen=True)
class PRStatusTable:
    """What a model's measurement status codes mean (the full tables are UNCONFIRMED).

    Attributes
    ----------
    usable : dict[int, str]
        Codes whose spectrum is kept, with the status phrase (``"ok"`` for 0).
    too_dark : frozenset[int]
        Too little light: the reading is reported as zero radiance.
    sync_failure : frozenset[int]
        The meter could not sync to the source: measure again with sync off (``SS0``).
    """

    usable: dict[int, str]
    too_dark: frozenset[int]
    sync_failure: frozenset[int]

    def meaning(self, code: int) -> str:
        if code in self.too_dark:
            return "too little light"
        if code in self.sync_failure:
            return "sync failure"
        return self.usable.get(code, "undocumented error")


#: PR-670 (Psychtoolbox PR670measspd.m): -8 too dark, -1/-10 sync failure, anything else an error
PR670_STATUS = PRStatusTable({0: "ok"}, frozenset({-8}), frozenset({-1, -10}))
#: PR-655 (Psychtoolbox PR655measspd.m, from the PR-650 code): -1/10 too dark, -8 sync failure, 18 usable
PR655_STATUS = PRStatusTable({0: "ok", 18: "low light"}, frozenset({-1, 10}), frozenset({-8}))
#: units codes of the data-code replies: 0 cd/m² (SI), 1 fL
PR_UNITS = {0: "cd/m^2", 1: "fL"}
_PR_DATA_LINE = re.compile(r"^\s*(\d+(?:\.\d*)?)\s*,\s*([-+.\deE]+)\s*$")


@dataclass(frozen=True)
class PRSpectrum:
    """An ``M5``/``D5`` reply: status, units code and the spectrum (empty on a bare error code)."""

    status: int
    units: str
    wavelength_nm: np.ndarray
    values: np.ndarray


def parse_pr_status(token: str) -> int:
    """The status field of a PR reply (``"00000"``, ``"0000"``, ``"-0008"``) as an int."""
    return _pr_code(token, r"[-+]?\d{1,6}", "reply status", "status", "a 4–5 digit status such as 00000", shown=40)


def parse_pr_spectrum(text: str) -> PRSpectrum:
    """Parse an ``M5`` reply: a header ``qqqqq,U,peak,radiometric,photon`` then ``wl,value`` lines.

    The header is the first line with 5 comma fields (drivers disagree on
    how many lines to skip); every line shaped ``wl,value`` after it is a
    data point. A reply that is only a status code gives empty arrays.
    """
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    if not lines:
        raise InstrumentProtocolError("PR spectrum reply is empty", expected="a header line and wl,value lines")
    header_at = next((i for i, line in enumerate(lines) if line.count(",") == 4), None)
    if header_at is None:
        if len(lines) == 1 and "," not in lines[0]:
            empty = np.empty(0)
            return PRSpectrum(parse_pr_status(lines[0]), "", empty, empty)
        raise InstrumentProtocolError(
            f"PR spectrum reply has no header line (first line {lines[0][:60]!r})",
            expected="qqqqq,U,peakWL,radiometric,photon",
        )
    fields = lines[header_at].split(",")
    status = parse_pr_status(fields[0])
    points = [m.groups() for m in map(_PR_DATA_LINE.match, lines[header_at + 1 :]) if m]
    if not points:
        raise InstrumentProtocolError(
            "PR spectrum reply has a header but no wl,value lines", expected="one wl,value line per wavelength"
        )
    w = np.array([_float(a, "PR wavelength") for a, _ in points])
    v = np.array([_float(b, f"PR value at {a} nm") for a, b in points])
    _check_grid(w, "PR spectrum")
    return PRSpectrum(status, fields[1].strip(), w, v)


def parse_pr_units(token: str) -> int:
    """The units field of a PR reply (``"0"``, ``"0000"``, ``"1"``) as an int: 0 cd/m², 1 fL."""
    return _pr_code(token, r"\d{1,5}", "units field", "units", "0 (cd/m²) or 1 (fL)", shown=20)


def _pr_code(token: str, pattern: str, field: str, kind: str, expected: str, *, shown: int) -> int:
    """A PR reply's integer code field matching ``pattern``; the error quotes ``shown`` characters."""
    token = token.strip()
    if not re.fullmatch(pattern, token):
        raise InstrumentProtocolError(f"PR {field} {token[:shown]!r} is not a {kind} code", expected=expected)
    return int(token)


def parse_pr_xyz(line: str) -> tuple[int, int, np.ndarray]:
    """Parse a data-code-2 reply ``qqqqq,U,X,Y,Z`` into (status, units code, XYZ (3,))."""
    fields = line.strip().split(",")
    if len(fields) != 5:
        raise InstrumentProtocolError(
            f"PR XYZ reply {line.strip()[:60]!r} has {len(fields)} fields", expected="qqqqq,U,X,Y,Z"
        )
    status = parse_pr_status(fields[0])
    return status, parse_pr_units(fields[1]), np.array([_float(f, "PR XYZ") for f in fields[2:]])


# -- Konica Minolta CS-2000 / CS-2000A (§2) -------------------------------------------------
KM_ERRORS = {
    "ER00": "bad command or wrong parameter count",
    "ER02": "measurement error or not ready",
    "ER05": "no user calibration values",
    "ER10": "over the measurement range",
    "ER17": "parameter error",
    "ER20": "no data",
    "ER51": "CCD Peltier abnormality",
    "ER52": "temperature count abnormality",
    "ER71": "outside the sync signal range",
    "ER81": "shutter abnormality",
    "ER82": "internal ND filter fault",
    "ER83": "measurement angle abnormality",
    "ER99": "program abnormality",
}
#: values per ``MEDR,1,0,k`` block, k = 1…4: 380–780 nm at 1 nm
KM_BLOCK_SIZES = (100, 100, 100, 101)


@dataclass(frozen=True)
class KMReply:
    """A CS-2000 reply line: ``code`` (``OK00``, ``ER10``…) and the data fields after it."""

    code: str
    fields: tuple[str, ...]


def parse_km_reply(line: str, command: str) -> KMReply:
    """Split a reply line; raise the instrument's ``ERxx`` as :class:`InstrumentReportedError`."""
    parts = [p.strip() for p in line.strip().split(",")]
    code = parts[0]
    if not re.fullmatch(r"(OK|ER)\d\d", code):
        raise InstrumentProtocolError(
            f"CS-2000 reply to {command} is {line.strip()[:60]!r}", expected="OK00[,data] or ERnn"
        )
    if code.startswith("ER"):
        meaning = KM_ERRORS.get(code, "undocumented error")
        raise InstrumentReportedError(f"CS-2000 answered {code} ({meaning}) to {command}", code=code)
    return KMReply(code, tuple(parts[1:]))


def parse_km_floats(reply: KMReply, command: str, n: int | None = None) -> np.ndarray:
    """The data fields as floats (ASCII format 0); ``n`` checks their number."""
    if n is not None and len(reply.fields) != n:
        raise InstrumentProtocolError(
            f"CS-2000 reply to {command} has {len(reply.fields)} values", expected=f"{n} values"
        )
    return np.array([_float(f, f"CS-2000 {command}") for f in reply.fields])


def km_spectrum(blocks: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Join the four ``MEDR,1,0,k`` blocks into 380–780 nm at 1 nm (401 values)."""
    values = np.concatenate(blocks) if blocks else np.empty(0)
    if values.size != sum(KM_BLOCK_SIZES):
        sizes = "/".join(str(b.size) for b in blocks)
        raise InstrumentProtocolError(
            f"CS-2000 spectrum has {values.size} values (blocks {sizes})",
            expected="100/100/100/101 values, 380–780 nm at 1 nm",
        )
    return np.arange(380.0, 781.0), values


#: what the CS-2000 sends in place of a value it could not calculate (firmware 1.01 sends 0)
KM_CALCULATION_ERROR = -9.9999e9
#: spectral luminance (cd/m²) above which an all-zero XYZ is firmware 1.01's calculation error
KM_ZERO_XYZ_FLOOR = 0.01


def km_check_calculated(wavelength_nm: np.ndarray, radiance: np.ndarray, XYZ: np.ndarray | None) -> None:
    """Refuse a reading holding the CS-2000's calculation-error value.

    ``-9.9999E+09`` in the spectrum or in X, Y, Z, or (firmware 1.01) X = Y = Z = 0
    although the spectrum holds light, raises :class:`InstrumentReportedError`
    (code ``"calculation error"``): such a value is no radiance.
    """
    where = [
        name
        for name, values in (("the spectrum", radiance), ("XYZ", XYZ))
        if values is not None and np.any(np.asarray(values) <= KM_CALCULATION_ERROR * 0.999)
    ]
    if not where and XYZ is not None and not np.any(XYZ):
        from colorstation.colorimetry import spectral_to_XYZ
        from colorstation.spectra import resample

        if spectral_to_XYZ(resample(wavelength_nm, radiance))[1] > KM_ZERO_XYZ_FLOOR:
            where = ["XYZ (0, as firmware 1.01 reports it, with light in the spectrum)"]
    if where:
        raise InstrumentReportedError(
            f"CS-2000 reported a calculation error ({KM_CALCULATION_ERROR:.4E}) in {' and '.join(where)}",
            code="calculation error",
            expected="a measurable target: check the focus, the aperture, the range (ND filter) and the light level",
        )


def km_XYZ(reply: KMReply) -> np.ndarray:
    """XYZ (cd/m²) from ``MEDR,2,0,00``: fields Le, Lv, X, Y, Z, x, y, …"""
    if len(reply.fields) < 5:
        raise InstrumentProtocolError(
            f"CS-2000 colorimetric reply has {len(reply.fields)} values", expected="Le, Lv, X, Y, Z, … (24 values)"
        )
    return np.array([_float(f, "CS-2000 XYZ") for f in reply.fields[2:5]])


# -- JETI specbos 1211 (§3) ---------------------------------------------------------------
ACK, NAK, BELL, ENQ = b"\x06", b"\x15", b"\x07", b"\x05"
SPECBOS_ERRORS = {
    4: "command error",
    7: "password error",
    8: "digit error",
    10: "argument 1 error",
    11: "argument 2 error",
    12: "argument 3 error",
    13: "argument 4 error",
    20: "parameter argument error",
    21: "config argument error",
    22: "control argument error",
    23: "read argument error",
    24: "fetch argument error",
    25: "measure argument error",
    26: "calculation argument error",
    27: "calibration argument error",
    120: "overexposed",
    121: "underexposed",
    123: "adaption of the integration time failed",
    140: "calibration data missing",
    141: "exceeded the calibrated wavelength range",
    147: "scan break",
    160: "timeout waiting for the optical trigger",
    251: "radiometric wavelength range error",
    280: "booted by battery",
}


def specbos_error_text(code: int) -> str:
    """Meaning of a specbos error number (ranges 130–139 missing dark/reference data, 200–232 RAM)."""
    if code in SPECBOS_ERRORS:
        return SPECBOS_ERRORS[code]
    if 130 <= code <= 139:
        return "missing dark or reference measurement"
    if 170 <= code <= 197:
        return "flash or calibration file error"
    if 200 <= code <= 232:
        return "RAM error"
    return "undocumented error"


def parse_specbos_error(line: str) -> int:
    """``*stat:err?`` answer: ``Error Code: 120`` (1201/1211) or ``120`` (15x1)."""
    m = re.fullmatch(r"\s*(?:Error Code:\s*)?(\d+)\s*", line.replace(ENQ.decode(), ""))
    if not m:
        raise InstrumentProtocolError(f"specbos error reply {line.strip()[:60]!r}", expected="Error Code: N")
    return int(m.group(1))


def parse_specbos_wave(line: str) -> float:
    """``Predefined start wave: 380`` / ``Predefined end wave: 1000`` → nm."""
    m = re.search(rf"wave:\s*({_NUMBER})", line)
    if not m:
        raise InstrumentProtocolError(
            f"specbos wavelength reply {line.strip()[:60]!r}", expected="Predefined start/end wave: N"
        )
    return float(m.group(1))


def parse_specbos_xyz(text: str) -> np.ndarray:
    """``*fetch:XYZ`` answer ``X: x Y: y Z: z`` (fields may be CR-separated) → (3,) cd/m²."""
    m = re.search(rf"X:\s*({_NUMBER})\s*Y:\s*({_NUMBER})\s*Z:\s*({_NUMBER})", text)
    if not m:
        raise InstrumentProtocolError(f"specbos XYZ reply {text.strip()[:60]!r}", expected="X: x Y: y Z: z")
    return np.array([float(g) for g in m.groups()])


def parse_specbos_Yxy(photometric: str, chromaticity: str) -> np.ndarray:
    """XYZ from ``Luminance[cd/m^2]: Y`` and ``Chrom_x: x Chrom_y: y`` (older firmware)."""
    m_Y = re.search(rf"Luminance\[cd/m\^2\]:\s*({_NUMBER})", photometric)
    m_xy = re.search(rf"Chrom_x:\s*({_NUMBER})\s*Chrom_y:\s*({_NUMBER})", chromaticity)
    if not (m_Y and m_xy):
        raise InstrumentProtocolError(
            "specbos photometric/chromaticity replies are malformed",
            expected="Luminance[cd/m^2]: Y and Chrom_x: x Chrom_y: y",
        )
    Y, x, y = float(m_Y.group(1)), float(m_xy.group(1)), float(m_xy.group(2))
    if y <= 0:
        return np.zeros(3)
    return np.array([x / y * Y, Y, (1 - x - y) / y * Y])


def parse_specbos_sprad(text: str, n_bands: int | None) -> np.ndarray:
    """``*fetch:sprad`` answer: two header tokens, then one value per band, each ending in CR.

    Returns (n,) W sr⁻¹ m⁻² nm⁻¹. With ``n_bands`` given, a reply holding
    exactly ``n_bands`` values and no header tokens is accepted too
    (UNCONFIRMED variant); with None, every token after the two headers is a band.
    """
    tokens = [t.strip() for t in text.replace(ENQ.decode(), "").split("\r")]
    while tokens and not tokens[-1]:
        tokens.pop()
    if n_bands is None or len(tokens) == n_bands + 2:
        tokens = tokens[2:]
    if len(tokens) != (n_bands if n_bands is not None else max(len(tokens), 2)):
        expected = f"{n_bands} values" if n_bands is not None else "at least 2 values"
        raise InstrumentProtocolError(
            f"specbos spectrum has {len(tokens)} values after the header",
            expected=f"2 header tokens and {expected}, each ending in CR",
        )
    # a "wavelength value" pair per band (spectraval style, UNCONFIRMED for the 1211): keep the value
    return np.array([_float(t.split()[-1] if t.split() else t, f"specbos band {i}") for i, t in enumerate(tokens)])


# -- ArgyllCMS spotread (§4.1) --------------------------------------------------------------
def parse_spotread(text: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Parse ``spotread -s -x`` output into (wavelength_nm (n,), radiance (n,) W, XYZ (3,) cd/m²).

    spotread prints emissive spectra in mW/(m²·sr·nm); the values are
    divided by 1000 in decimal, so every printed digit survives.
    """
    m = re.search(rf"Spectrum from\s+({_NUMBER})\s+to\s+({_NUMBER})\s+nm in\s+(\d+)\s+steps\s*\n([^\n]*)", text)
    if not m:
        raise InstrumentProtocolError(
            "spotread printed no spectrum", expected="'Spectrum from A to B nm in N steps' (spotread -s)"
        )
    start, end, n = float(m.group(1)), float(m.group(2)), int(m.group(3))
    tokens = [t for t in m.group(4).replace(",", " ").split() if t]
    if len(tokens) != n or n < 2:
        raise InstrumentProtocolError(f"spotread spectrum has {len(tokens)} values", expected=f"{n} values")
    try:
        values = np.array([float(Decimal(t).scaleb(-3)) for t in tokens])
    except InvalidOperation:
        raise InstrumentProtocolError("spotread spectrum holds a non-number", expected="numbers") from None
    if not np.all(np.isfinite(values)):
        raise InstrumentProtocolError("spotread spectrum holds a non-finite value", expected="finite numbers")
    m_xyz = re.search(rf"Result is XYZ:\s*({_NUMBER})\s+({_NUMBER})\s+({_NUMBER})", text)
    if not m_xyz:
        raise InstrumentProtocolError("spotread printed no result line", expected="' Result is XYZ: X Y Z, …'")
    return np.linspace(start, end, n), values, np.array([float(g) for g in m_xyz.groups()])
