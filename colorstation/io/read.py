"""Bring existing measurements in: ArgyllCMS .ti3/CGATS, CSV spectra, CxF3.

- A CGATS file with ``RGB_R RGB_G RGB_B`` and spectral fields (ArgyllCMS
  ``dispread -s`` output, or our own .ti3) is a LUT measurement: it is read
  by :func:`colorstation.io.ti3.load_lut` (Argyll's Y = 100
  normalisation and mW units undone) and can be written back in the
  contract layout (absolute, 380–780 nm at 5 nm).
- Any other CGATS table with ``SPEC_nnn`` fields gives one spectrum per
  data set, named by ``SAMPLE_NAME`` or ``SAMPLE_ID``.
- A CSV file has a ``wavelength_nm`` column and one column per spectrum.
- A CxF3 file (:mod:`colorstation.io.cxf`) gives its reflectance spectra.

Every failure is a :class:`ColorstationError` naming the file and what was
expected.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

from colorstation.errors import MeasurementError, SpectrumError
from colorstation.spectra import Spectrum, validate_samples

CXF_SUFFIXES = {".cxf", ".mxf", ".xml"}


def read_csv_spectra(path: str | Path, kind: str = "relative") -> list[tuple[str, Spectrum]]:
    """A CSV with header ``wavelength_nm,NAME1,NAME2…``: one (name, Spectrum) per value column."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise SpectrumError("file not found", file=path, expected="a CSV of spectra") from None
    except UnicodeDecodeError:
        raise SpectrumError("not a text file", file=path, expected="a CSV of spectra") from None
    rows = [r for r in csv.reader(text.splitlines()) if r and not r[0].lstrip().startswith("#")]
    if not rows or len(rows[0]) < 2 or not rows[0][0].strip().lower().startswith("wavelength"):
        raise SpectrumError(
            f"header is {rows[0] if rows else 'missing'}",
            file=path,
            key="line 1",
            expected="wavelength_nm,NAME[,NAME…]",
        )
    names = [h.strip() or f"column {i + 2}" for i, h in enumerate(rows[0][1:])]
    table = []
    for n, row in enumerate(rows[1:], start=2):
        if len(row) != len(names) + 1:
            raise SpectrumError(
                f"{len(row)} columns", file=path, key=f"line {n}", expected=f"{len(names) + 1} columns as in the header"
            )
        try:
            table.append([float(x) for x in row])
        except ValueError:
            raise SpectrumError(f"not a number in {row!r}", file=path, key=f"line {n}", expected="numbers") from None
    out = []
    for c, name in enumerate(names, start=1):
        w, v = validate_samples([r[0] for r in table], [r[c] for r in table], source=str(path), key=name)
        out.append((name, Spectrum(w, v, kind, f"{path}#{name}")))
    return out


def read_cgats_spectra(path: str | Path, kind: str = "relative") -> list[tuple[str, Spectrum]]:
    """Every data set of every CGATS table with spectral fields, as (name, Spectrum)."""
    from colorstation.io.cgats import read_cgats
    from colorstation.io.cgats_spectra import spectral_fields, table_spectra

    out = []
    for table in read_cgats(path):
        if not spectral_fields(table):
            continue
        _, wavelength, values = table_spectra(table)
        label = next((f for f in ("SAMPLE_NAME", "SAMPLE_ID") if table.has(f)), None)
        for r, row in enumerate(table.rows):
            name = row[table.index(label)] if label else f"set {r + 1}"
            w, v = validate_samples(wavelength, values[r], source=str(path), key=table.where(r))
            out.append((name, Spectrum(w, v, kind, f"{path}#{name}")))
    if not out:
        raise SpectrumError("no table has spectral fields", file=path, expected="a CGATS table with SPEC_nnn fields")
    return out


def is_cgats(path: Path) -> bool:
    """Whether the file reads as CGATS text (a data format block)."""
    try:
        head = path.read_bytes()[:200_000].decode("latin-1")
    except OSError:
        return False
    return "BEGIN_DATA_FORMAT" in head.upper()


def is_lut_measurement(path: Path) -> bool:
    """A CGATS file whose first data table has RGB drive fields."""
    from colorstation.io.cgats import read_cgats

    tables = [t for t in read_cgats(path) if t.fields]
    return bool(tables) and all(tables[0].has(f) for f in ("RGB_R", "RGB_G", "RGB_B"))


def import_lut(path: str | Path):
    """Read an ArgyllCMS (or colorstation) .ti3 LUT measurement as a :class:`SpectralLUT`."""
    from colorstation.io.cgats import read_cgats
    from colorstation.io.cgats_spectra import spectral_fields
    from colorstation.io.ti3 import load_lut

    tables = [t for t in read_cgats(path) if t.fields]
    if tables and not spectral_fields(tables[0]):
        raise MeasurementError(
            "the measurement has XYZ but no spectra",
            file=path,
            key="SPEC_nnn",
            expected="spectral readings (ArgyllCMS: dispread -s)",
        )
    return load_lut(path)


def convert_lut(source: str | Path, out: str | Path):
    """Write ``source`` (an Argyll .ti3) in the contract layout at ``out``; returns the :class:`SpectralLUT`."""
    from colorstation.io.ti3 import lut_to_rows, write_lut

    lut = import_lut(source)
    rgb, radiance, XYZ = lut_to_rows(lut)
    keywords = {"DESCRIPTOR": "colorstation spectral LUT measurement (imported)", "IMPORTED_FROM": str(source)}
    for key in ("INSTRUMENT", "TARGET_INSTRUMENT", "MEASUREMENT_PIXEL", "CREATED"):
        if key in lut.keywords:
            keywords[key] = lut.keywords[key]
    write_lut(out, rgb, radiance, XYZ, keywords)
    return lut


def import_spectra(path: str | Path) -> tuple[list[tuple[str, Spectrum]], list[str]]:
    """Spectra of a CxF3, CSV or CGATS file: ((name, Spectrum) list, warnings)."""
    path = Path(path)
    if not path.exists():
        raise SpectrumError("file not found", file=path, expected="a CxF3, CSV or CGATS file")
    if path.suffix.lower() in CXF_SUFFIXES:
        from colorstation.io.cxf import read_cxf

        cxf = read_cxf(path)
        return [(s.name, s.spectrum) for s in cxf.samples], list(cxf.warnings)
    if is_cgats(path):
        return read_cgats_spectra(path), []
    if path.suffix.lower() in {".csv", ".txt"}:
        return read_csv_spectra(path), []
    raise SpectrumError(
        f"unknown file type {path.suffix!r}", file=path, expected="CxF3 (.cxf), CSV (.csv) or CGATS/.ti3"
    )


def safe_name(name: str) -> str:
    """A file name for a spectrum name."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "spectrum"


def write_spectrum_csv(path: str | Path, spectrum: Spectrum) -> None:
    """``wavelength_nm,value`` lines with repr-exact numbers (formats.md spectrum file)."""
    lines = ["wavelength_nm,value"] + [
        f"{float(w)!r},{float(v)!r}" for w, v in zip(spectrum.wavelength_nm, spectrum.values)
    ]
    Path(path).write_text("\n".join(lines) + "\n")


def import_file(source: str | Path, out: str | Path) -> list[str]:
    """Convert ``source``: a LUT measurement to the .ti3 ``out``, spectra to CSV files in the directory ``out``.

    Returns the lines to report (files written, warnings).
    """
    source, out = Path(source), Path(out)
    if (
        source.exists()
        and source.suffix.lower() not in CXF_SUFFIXES
        and is_cgats(source)
        and is_lut_measurement(source)
    ):
        lut = convert_lut(source, out)
        lines = [f"{out}: {lut.radiance.shape[0]}×{lut.radiance.shape[1]}×{lut.radiance.shape[2]} nodes"]
        return lines + [f"warning: {w}" for w in lut.warnings]
    spectra, warnings = import_spectra(source)
    if out.suffix.lower() in {".ti3", ".csv"}:
        raise SpectrumError(
            "spectra are written one CSV per spectrum into a directory", file=out, expected="--out DIRECTORY"
        )
    out.mkdir(parents=True, exist_ok=True)
    lines, used = [], set()
    for name, spectrum in spectra:
        stem = safe_name(name)
        k = 2
        while stem in used:
            stem, k = f"{safe_name(name)}_{k}", k + 1
        used.add(stem)
        write_spectrum_csv(out / f"{stem}.csv", spectrum)
        lines.append(str(out / f"{stem}.csv"))
    return lines + [f"warning: {w}" for w in warnings]
