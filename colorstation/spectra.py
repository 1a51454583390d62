"""Spectral distributions: the :class:`Spectrum` type, reading and resampling.

Every spectrum inside the engine is sampled on :data:`WORKING_SHAPE`
(380–780 nm, 5 nm, 81 bands: the .ti3 ``SPEC_380 … SPEC_780`` layout).
Resampling uses colour-science (``SpectralDistribution.align``: Sprague or
cubic-spline interpolation inside the data, constant extrapolation outside).
"""

from __future__ import annotations

import csv
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from colorstation.errors import SpectrumError

warnings.filterwarnings("ignore", message=".*Matplotlib.*")
import colour  # noqa: E402  (after the filter: colour warns at import)

WORKING_SHAPE = colour.SpectralShape(380, 780, 5)
WAVELENGTHS = np.asarray(WORKING_SHAPE.wavelengths, dtype=np.float64)


@dataclass(frozen=True)
class Spectrum:
    """A sampled spectral quantity.

    Attributes
    ----------
    wavelength_nm : (n,) float64, strictly increasing
    values : (n,) float64
        Reflectance (0…1), irradiance (W m⁻² nm⁻¹) or radiance
        (W sr⁻¹ m⁻² nm⁻¹), as ``kind`` says.
    kind : str
        ``"reflectance"``, ``"irradiance"``, ``"radiance"`` or ``"relative"``.
    source : str
        Where it came from (file path), for error messages.
    """

    wavelength_nm: np.ndarray
    values: np.ndarray
    kind: str = "relative"
    source: str = ""

    def resampled(self, shape=WORKING_SHAPE) -> np.ndarray:
        """Values on ``shape`` (default the working shape), (n_λ,) float64."""
        return resample(self.wavelength_nm, self.values, shape, source=self.source)


def validate_samples(wavelength_nm, values, *, source="", key="values") -> tuple[np.ndarray, np.ndarray]:
    """Check a sampled spectrum and return it as float64 arrays.

    Raises
    ------
    SpectrumError
        On mismatched lengths, fewer than 2 samples, non-increasing
        wavelengths, or NaN/inf values.
    """
    w = np.asarray(wavelength_nm, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if w.ndim != 1 or w.shape != v.shape[-1:]:
        raise SpectrumError(
            "wavelengths and values differ in length", file=source, key=key, expected="one value per wavelength"
        )
    if w.size < 2:
        raise SpectrumError("fewer than 2 samples", file=source, key=key, expected="a sampled spectrum")
    if not np.all(np.isfinite(w)) or np.any(np.diff(w) <= 0):
        raise SpectrumError(
            "wavelengths are not strictly increasing",
            file=source,
            key="wavelength_nm",
            expected="increasing wavelengths in nm",
        )
    bad = ~np.isfinite(v)
    if np.any(bad):
        where = np.argwhere(bad)[0][-1]
        raise SpectrumError(
            f"value at {w[where]:g} nm is not a finite number", file=source, key=key, expected="finite numbers"
        )
    return w, v


def resample(wavelength_nm, values, shape=WORKING_SHAPE, *, source="") -> np.ndarray:
    """Resample spectra onto ``shape`` with colour-science.

    Parameters
    ----------
    wavelength_nm : (n,) float
    values : (n,) or (m, n) float
    shape : colour.SpectralShape

    Returns
    -------
    (n_λ,) or (m, n_λ) float64
    """
    w, v = validate_samples(wavelength_nm, values, source=source)
    target = np.asarray(shape.wavelengths, dtype=np.float64)
    if w.shape == target.shape and np.allclose(w, target):
        return v.copy()
    rows = np.atleast_2d(v)
    out = np.empty((rows.shape[0], target.size))
    # colour's default interpolators (Sprague, cubic spline) need 6 or more
    # samples; coarser spectra (some instruments report 5 bands) are linear.
    kwargs = {"interpolator": colour.LinearInterpolator} if w.size < 6 else {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i, row in enumerate(rows):
            sd = colour.SpectralDistribution(dict(zip(w, row)))
            out[i] = sd.align(shape, **kwargs).values
    return out[0] if v.ndim == 1 else out


def read_spectrum_csv(path: str | Path, kind: str = "relative") -> Spectrum:
    """Read a ``wavelength_nm,value`` CSV file (header required)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SpectrumError("file not found", file=path, expected="a spectrum CSV") from None
    except UnicodeDecodeError:
        raise SpectrumError("not a text file", file=path, expected="a spectrum CSV") from None
    rows = [r for r in csv.reader(text.splitlines()) if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise SpectrumError("file is empty", file=path, expected="header wavelength_nm,value")
    header = [h.strip().lower() for h in rows[0]]
    if len(header) < 2 or not header[0].startswith("wavelength"):
        raise SpectrumError(
            f"unexpected header {rows[0]!r}", file=path, key="line 1", expected="header wavelength_nm,value"
        )
    w, v = [], []
    for n, row in enumerate(rows[1:], start=2):
        if len(row) < 2:
            raise SpectrumError("fewer than 2 columns", file=path, key=f"line {n}", expected="wavelength_nm,value")
        try:
            w.append(float(row[0]))
            v.append(float(row[1]))
        except ValueError:
            raise SpectrumError(
                f"not a number: {row[:2]!r}", file=path, key=f"line {n}", expected="wavelength_nm,value as numbers"
            ) from None
    w, v = validate_samples(w, v, source=str(path))
    return Spectrum(w, v, kind, str(path))


def read_spectrum(path: str | Path, kind: str = "relative") -> Spectrum:
    """Read a spectrum file: CSV, or CGATS with ``SPEC_nnn`` fields (first set)."""
    path = Path(path)
    if path.suffix.lower() in {".csv", ".txt"} or not path.exists():
        return read_spectrum_csv(path, kind)
    from colorstation.io.cgats_spectra import read_spectrum_cgats

    return read_spectrum_cgats(path, kind)


def check_reflectance(spectrum: Spectrum, *, key="reflectance") -> Spectrum:
    """Reject reflectances outside 0…1 (a little over 1 is allowed for fluorescence/noise)."""
    if np.any(spectrum.values < 0) or np.any(spectrum.values > 1.5):
        raise SpectrumError(
            "reflectance outside 0…1.5", file=spectrum.source, key=key, expected="reflectance factors between 0 and 1"
        )
    return spectrum
