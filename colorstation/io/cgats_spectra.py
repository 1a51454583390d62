"""Spectral columns of CGATS / ArgyllCMS tables (``SPEC_380`` …) and spectra read from them."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from colorstation.errors import CGATSError, SpectrumError
from colorstation.io.cgats import CGATSTable, read_cgats
from colorstation.spectra import Spectrum, validate_samples

# Spectral column names: Argyll SPEC_380; other producers' SPECTRAL_380 / nm380 (instruments.md §5).
_SPECTRAL_FIELD = re.compile(r"^(?:SPEC_|SPECTRAL_|NM)(\d+(?:\.\d+)?)$", re.IGNORECASE)
#: the same names anywhere in a text (to tell what a file that does not parse was meant to hold)
SPECTRAL_FIELD_TEXT = re.compile(r"(?<![\w])(?:SPEC_|SPECTRAL_|NM)\d{3}(?![\w])", re.IGNORECASE)


def _keyword_number(table: CGATSTable, name: str) -> float:
    try:
        value = float(table.keywords[name])
    except ValueError:
        value = float("nan")
    if not np.isfinite(value):
        raise CGATSError(
            f"{table.keywords[name]!r} is not a number", file=table.source, key=name, expected="a finite number"
        )
    return value


def spectral_fields(table: CGATSTable) -> list[tuple[str, float]]:
    """``(field name, nominal wavelength nm)`` of each spectral field, in file order."""
    return [(name, float(m.group(1))) for name in table.fields if (m := _SPECTRAL_FIELD.match(name))]


def table_spectra(table: CGATSTable) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Spectral columns of a table in increasing wavelength: names (n,), wavelength_nm (n,), values (n_sets, n).

    Wavelengths come from ``SPECTRAL_BANDS`` / ``SPECTRAL_START_NM`` /
    ``SPECTRAL_END_NM`` when all three are present (field names carry only
    the nearest integer nm), else from the field names. Values are divided by
    ``SPECTRAL_NORM`` when present (Argyll ``.sp`` convention) and may hold
    NaN. Raises CGATSError on no spectral fields, band keywords that
    contradict the field names, a non-numeric value or keyword.
    """
    found = sorted(spectral_fields(table), key=lambda f: f[1])
    if not found:
        raise CGATSError(
            "no spectral fields",
            file=table.source,
            key=table.file_type,
            expected="SPEC_nnn fields (or SPECTRAL_nnn, nmnnn)",
        )
    names = [f[0] for f in found]
    nominal = np.array([f[1] for f in found])
    wavelength = nominal
    band_keys = ("SPECTRAL_BANDS", "SPECTRAL_START_NM", "SPECTRAL_END_NM")
    if all(k in table.keywords for k in band_keys):
        bands, start, end = (_keyword_number(table, k) for k in band_keys)
        if bands != len(names):
            raise CGATSError(
                f"SPECTRAL_BANDS is {table.keywords['SPECTRAL_BANDS']} but the table has {len(names)} spectral fields",
                file=table.source,
                key="SPECTRAL_BANDS",
                expected="one spectral field per band",
            )
        wavelength = np.linspace(start, end, len(names))
        worst = int(np.argmax(np.abs(wavelength - nominal)))
        if abs(wavelength[worst] - nominal[worst]) > 0.5 + 1e-6:
            raise CGATSError(
                f"band {worst + 1} is at {wavelength[worst]:g} nm by SPECTRAL_START_NM/END_NM "
                f"but its field is {names[worst]}",
                file=table.source,
                key="SPECTRAL_START_NM",
                expected="field names rounded from the band wavelengths",
            )
    values = table.columns(names)
    if "SPECTRAL_NORM" in table.keywords:
        norm = _keyword_number(table, "SPECTRAL_NORM")
        if norm <= 0:
            raise CGATSError(
                f"SPECTRAL_NORM is {norm:g}", file=table.source, key="SPECTRAL_NORM", expected="a positive divisor"
            )
        values = values / norm
    return names, wavelength, values


def read_spectrum_cgats(path: str | Path, kind: str = "relative") -> Spectrum:
    """The first data set of the first table with spectral fields.

    Raises CGATSError when the file breaks the CGATS rules, SpectrumError when
    no table has spectral fields or data, or a value is not finite.
    """
    for table in read_cgats(path):
        if spectral_fields(table):
            if not table.rows:
                raise SpectrumError(
                    "spectral table has no data sets", file=path, key=table.file_type, expected="at least one data set"
                )
            names, wavelength, values = table_spectra(table)
            w, v = validate_samples(wavelength, values[0], source=str(path), key=table.where(0))
            return Spectrum(w, v, kind, str(path))
    raise SpectrumError(
        "no table has spectral fields",
        file=path,
        expected="a CGATS table with SPEC_nnn fields (or SPECTRAL_nnn, nmnnn)",
    )
