"""Spectrum files: CSV (``wavelength_nm,NAME…``) and CGATS with ``SPEC_nnn`` fields.

CSV is read by colour-science (:func:`colour.read_sds_from_csv_file`, numpy's
``genfromtxt`` underneath); this module puts the file, line and expectation
on what goes wrong, and never echoes a file's contents into an error (a
mistyped path may point at a file that is not ours to show).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import colour
import numpy as np

from colorstation.errors import SpectrumError
from colorstation.spectra import Spectrum, validate_samples

CSV_SUFFIXES = {".csv", ".txt"}
_GENFROMTXT_LINE = re.compile(r"Line #(\d+) \(got (\d+) columns instead of (\d+)\)")


def _data_lines(text: str) -> list[int]:
    """1-based line numbers of the rows genfromtxt reads as data (not blank, not a # comment, not the header)."""
    lines = [
        n for n, line in enumerate(text.splitlines(), start=1) if line.strip() and not line.lstrip().startswith("#")
    ]
    return lines[1:]


def _read_text(path: Path, expected: str) -> str:
    if path.is_dir():
        raise SpectrumError("is a directory", file=path, expected=expected)
    try:
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise SpectrumError("file not found", file=path, expected=expected) from None
    except UnicodeDecodeError:
        raise SpectrumError("not a text file", file=path, expected=expected) from None
    except OSError as exc:
        raise SpectrumError(f"cannot be read ({exc.strerror})", file=path, expected=expected) from None


def read_csv_spectra(path: str | Path, kind: str = "relative") -> list[tuple[str, Spectrum]]:
    """Every value column of a CSV with header ``wavelength_nm,NAME1[,NAME2…]``.

    Parameters
    ----------
    path : the CSV file
    kind : ``"reflectance"``, ``"irradiance"``, ``"radiance"`` or ``"relative"``

    Returns
    -------
    list of (name, :class:`Spectrum`), in column order

    Raises
    ------
    SpectrumError
        Naming the file, the line and what was expected.
    """
    path = Path(path)
    expected = "a CSV with header wavelength_nm,NAME[,NAME…]"
    text = _read_text(path, expected)
    header = next((line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")), "")
    columns = [h.strip() for h in header.split(",")]
    if len(columns) < 2 or not columns[0].lower().startswith("wavelength"):
        raise SpectrumError("the first line is not a wavelength_nm header", file=path, key="line 1", expected=expected)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy warns on empty input; reported below
            data = colour.io.read_spectral_data_from_csv_file(str(path), encoding="utf-8-sig", invalid_raise=True)
    except ValueError as exc:
        found = _GENFROMTXT_LINE.search(str(exc))
        where = f"line {found.group(1)}" if found else None
        got = f"{found.group(2)} columns" if found else "a malformed row"
        raise SpectrumError(got, file=path, key=where, expected=f"{len(columns)} columns as in the header") from None
    names = list(data)
    if not names or np.atleast_1d(data[names[0]]).size == 0:
        raise SpectrumError("no data rows", file=path, expected=expected)
    table = np.stack([np.atleast_1d(data[n]) for n in names], axis=1)
    bad = np.argwhere(~np.isfinite(table))
    if bad.size:
        row, col = bad[0]
        lines = _data_lines(text)
        raise SpectrumError(
            f"column {names[col]!r}: not a number, or not finite",
            file=path,
            key=f"line {lines[row]}" if row < len(lines) else None,
            expected="finite numbers",
        )
    out = []
    for c, name in enumerate(names[1:], start=1):
        w, v = validate_samples(table[:, 0], table[:, c], source=str(path), key=name or f"column {c + 1}")
        out.append((name or f"column {c + 1}", Spectrum(w, v, kind, f"{path}#{name}")))
    return out


def read_spectrum_csv(path: str | Path, kind: str = "relative") -> Spectrum:
    """The first value column of a ``wavelength_nm,value`` CSV (formats.md "Spectrum file")."""
    return read_csv_spectra(path, kind)[0][1]


def read_spectrum(path: str | Path, kind: str = "relative") -> Spectrum:
    """A spectrum file: CSV, or CGATS with ``SPEC_nnn`` fields (its first data set).

    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "grey.csv"
    >>> _ = f.write_text("wavelength_nm,value\\n380,0.5\\n780,0.5\\n")
    >>> read_spectrum(f, "reflectance").values.tolist()
    [0.5, 0.5]
    """
    path = Path(path)
    if path.suffix.lower() in CSV_SUFFIXES or not path.exists():
        return read_spectrum_csv(path, kind)
    from colorstation.io.cgats_spectra import read_spectrum_cgats

    return read_spectrum_cgats(path, kind)
