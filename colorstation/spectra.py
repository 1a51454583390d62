"""Spectral distributions: the :class:`Spectrum` type, its checks and resampling.

Files are read by :mod:`colorstation.io.spectrum_files`.

Every spectrum inside the engine is sampled on :data:`WORKING_SHAPE`
(380–780 nm, 5 nm, 81 bands: the .ti3 ``SPEC_380 … SPEC_780`` layout).
Resampling uses colour-science (``SpectralDistribution.align``: Sprague or
cubic-spline interpolation inside the data, constant extrapolation outside).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import colour
import numpy as np

from colorstation.errors import SpectrumError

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


def check_reflectance(spectrum: Spectrum, *, key="reflectance") -> Spectrum:
    """Reject reflectances outside 0…1 (a little over 1 is allowed for fluorescence/noise)."""
    if np.any(spectrum.values < 0) or np.any(spectrum.values > 1.5):
        raise SpectrumError(
            "reflectance outside 0…1.5", file=spectrum.source, key=key, expected="reflectance factors between 0 and 1"
        )
    return spectrum
