"""Bring existing measurements in: ArgyllCMS .ti3/CGATS, CSV spectra, CxF3.

What a file is decides where it goes, not which columns it happens to have:

- A display measurement (``DEVICE_CLASS "DISPLAY"``, or a ``CTI3`` table
  without a device class) with ``RGB_R RGB_G RGB_B`` drive values is a LUT
  measurement: it is read by :func:`colorstation.io.ti3.load_lut` (Argyll's
  Y = 100 normalisation and mW units undone) and written back in the
  contract layout (absolute, 380–780 nm at 5 nm). One whose patches are not
  a full R × G × B grid (most DisplayCAL charts) is no LUT; its spectra are
  imported one per patch, with a warning saying so.
- Any other CGATS table with spectral fields (``SPEC_nnn``, ``nmNNN``, …)
  gives one spectrum per data set, named by ``SAMPLE_NAME`` or
  ``SAMPLE_ID``: X-Rite reflectance exports also carry 0–255 sRGB columns
  and are spectra, not LUTs.
- A CSV file has a ``wavelength_nm`` column and one column per spectrum.
- A CxF3 file (:mod:`colorstation.io.cxf`) gives its reflectance spectra.

A file with readings but no spectra (XYZ or Lab only, as most DisplayCAL
``.ti3`` are) gets one refusal, starting "no spectra", that says what would
make it usable. Every failure is a :class:`ColorstationError` naming the
file and what was expected.
"""

from __future__ import annotations

import re
from pathlib import Path

from colorstation.errors import MeasurementError, SpectrumError
from colorstation.io.spectrum_files import CSV_SUFFIXES, read_csv_spectra
from colorstation.spectra import Spectrum, validate_samples

CXF_SUFFIXES = {".cxf", ".mxf", ".xml"}
# keys of the load_lut errors that mean "the patches are no full R × G × B grid"
_GRID_KEYS = {"RGB_R", "RGB_G", "RGB_B", "RGB_R RGB_G RGB_B"}


def read_cgats_spectra(path: str | Path, kind: str = "relative", tables=None) -> list[tuple[str, Spectrum]]:
    """Every data set of every CGATS table with spectral fields, as (name, Spectrum).

    ``tables`` are the file's tables when already read.
    """
    from colorstation.io.cgats import read_cgats
    from colorstation.io.cgats_spectra import spectral_fields, table_spectra

    out = []
    for table in read_cgats(path) if tables is None else tables:
        if not spectral_fields(table):
            continue
        _, wavelength, values = table_spectra(table)
        label = next((f for f in ("SAMPLE_NAME", "SAMPLE_ID") if table.has(f)), None)
        for r, row in enumerate(table.rows):
            name = row[table.index(label)] if label else f"set {r + 1}"
            w, v = validate_samples(wavelength, values[r], source=str(path), key=table.where(r))
            out.append((name, Spectrum(w, v, kind, f"{path}#{name}")))
    if not out:
        raise no_spectra(path, tables or [])
    return out


def no_spectra(path, tables, detail: str = "", error=SpectrumError):
    """The refusal of a file that holds readings but no spectra, saying what would make it usable."""
    fields = {f.upper() for t in tables for f in t.fields}
    kinds = (("XYZ", "XYZ_"), ("Lab", "LAB_"), ("density", "D_"))
    held = [name for name, prefix in kinds if any(f.startswith(prefix) for f in fields)]
    what = f"{' and '.join(held)} readings but no spectra" if held else "no spectral readings"
    return error(
        f"no spectra: the file holds {what}; colour-critical compensation needs spectra{detail}",
        file=path,
        key="SPEC_nnn",
        expected="a spectral measurement: for a projector LUT ArgyllCMS dispread -s (or colorstation measure lut), "
        "for a material an on-object measurement exported with spectral fields (SPEC_nnn, nmNNN) or as CxF3",
    )


def is_cgats(path: Path) -> bool:
    """Whether the file reads as CGATS text (a data format block)."""
    try:
        head = path.read_bytes()[:200_000].decode("latin-1")
    except OSError:
        return False
    return "BEGIN_DATA_FORMAT" in head.upper() or "BEGIN_DATA" in head.upper()


def _mentions_spectra(path: Path) -> bool:
    """Whether the raw text names any spectral field (used when the file does not parse)."""
    from colorstation.io.cgats_spectra import SPECTRAL_FIELD_TEXT

    return SPECTRAL_FIELD_TEXT.search(path.read_bytes().decode("latin-1")) is not None


def lut_table(tables):
    """The display measurement with drive values among ``tables`` (a LUT measurement), or None."""
    for table in tables:
        if not all(table.has(f) for f in ("RGB_R", "RGB_G", "RGB_B")):
            continue
        device_class = table.keywords.get("DEVICE_CLASS", "").strip().upper()
        if device_class == "DISPLAY" or (not device_class and table.file_type.upper() == "CTI3"):
            return table
    return None


def import_lut(path: str | Path, tables=None):
    """Read an ArgyllCMS (or colorstation) .ti3 LUT measurement as a :class:`SpectralLUT`."""
    from colorstation.io.cgats import read_cgats
    from colorstation.io.cgats_spectra import spectral_fields
    from colorstation.io.ti3 import load_lut

    tables = read_cgats(path) if tables is None else tables
    table = lut_table(tables)
    if table is not None and not spectral_fields(table):
        raise no_spectra(path, [table], error=MeasurementError)
    return load_lut(path)


def convert_lut(source: str | Path, out: str | Path, tables=None):
    """Write ``source`` (an Argyll .ti3) in the contract layout at ``out``; returns the :class:`SpectralLUT`."""
    from colorstation.io.ti3 import lut_to_rows, write_lut

    lut = import_lut(source, tables)
    rgb, radiance, XYZ = lut_to_rows(lut)
    keywords = {"DESCRIPTOR": "colorstation spectral LUT measurement (imported)", "IMPORTED_FROM": str(source)}
    for key in ("INSTRUMENT", "TARGET_INSTRUMENT", "MEASUREMENT_PIXEL", "CREATED"):
        if key in lut.keywords:
            keywords[key] = lut.keywords[key]
    write_lut(out, rgb, radiance, XYZ, keywords)
    return lut


def _read_tables(path: Path):
    """The CGATS tables; a file that breaks the rules and names no spectral field gets the no-spectra refusal."""
    from colorstation.errors import CGATSError
    from colorstation.io.cgats import read_cgats

    try:
        return read_cgats(path)
    except CGATSError as exc:
        if path.exists() and not _mentions_spectra(path):
            raise no_spectra(path, [], f" (and it breaks the CGATS rules: {exc.key}: {exc.message})") from None
        raise


def import_spectra(path: str | Path, tables=None) -> tuple[list[tuple[str, Spectrum]], list[str]]:
    """Spectra of a CxF3, CSV or CGATS file: ((name, Spectrum) list, warnings)."""
    path = Path(path)
    if not path.exists():
        raise SpectrumError("file not found", file=path, expected="a CxF3, CSV or CGATS file")
    if path.suffix.lower() in CXF_SUFFIXES:
        from colorstation.io.cxf import read_cxf

        cxf = read_cxf(path)
        return [(s.name, s.spectrum) for s in cxf.samples], list(cxf.warnings)
    if tables is not None or is_cgats(path):
        return read_cgats_spectra(path, tables=_read_tables(path) if tables is None else tables), []
    if path.suffix.lower() in CSV_SUFFIXES:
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

    An existing directory ``out`` receives a LUT measurement as ``<source stem>.ti3``.
    Returns the lines to report (files written, warnings).
    """
    source, out = Path(source), Path(out)
    tables, notes = None, []
    if source.exists() and source.suffix.lower() not in CXF_SUFFIXES and is_cgats(source):
        tables = _read_tables(source)
        if lut_table(tables) is not None:
            target = out / f"{source.stem}.ti3" if out.is_dir() else out
            try:
                lut = convert_lut(source, target, tables)
            except MeasurementError as exc:
                if exc.key not in _GRID_KEYS:
                    raise
                notes.append(f"not a spectral LUT ({exc.message}); its spectra are imported one per patch")
            else:
                lines = [f"{target}: {lut.radiance.shape[0]}×{lut.radiance.shape[1]}×{lut.radiance.shape[2]} nodes"]
                return lines + [f"warning: {w}" for w in lut.warnings]
    spectra, warnings = import_spectra(source, tables)
    if out.suffix.lower() in {".ti3", ".csv"}:
        raise SpectrumError(
            "spectra are written one CSV per spectrum into a directory" + (f" ({notes[0]})" if notes else ""),
            file=out,
            expected="--out DIRECTORY",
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
    return lines + [f"warning: {w}" for w in notes + warnings]
