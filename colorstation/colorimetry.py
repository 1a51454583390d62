"""Colorimetry on colour-science: absolute XYZ, reference white, CIELAB, ΔE.

Conventions (see docs/formats.md): XYZ is absolute in cd/m² (K_m = 683 lm/W);
CIELAB is relative to the scene's reference white ``XYZ_n`` (absolute).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import colour
import numpy as np

from colorstation.errors import SceneError
from colorstation.spectra import WORKING_SHAPE, Spectrum

K_m = 683.0  # lm/W, maximum luminous efficacy (CIE 015)
DEFAULT_OBSERVER = "CIE 1931 2 Degree Standard Observer"


@lru_cache(maxsize=8)
def _cmfs(observer: str) -> np.ndarray:
    if observer not in colour.MSDS_CMFS:
        raise SceneError(
            f"unknown observer {observer!r}",
            key="observer",
            expected="a colour-science CMFS name, e.g. 'CIE 1931 2 Degree Standard Observer'",
        )
    cmfs = colour.MSDS_CMFS[observer].copy().align(WORKING_SHAPE)
    values = np.asarray(cmfs.values, dtype=np.float64)
    values.setflags(write=False)
    return values


def cmfs(observer: str = DEFAULT_OBSERVER) -> np.ndarray:
    """Colour matching functions x̄, ȳ, z̄ on the working shape, (n_λ, 3)."""
    return _cmfs(observer)


def spectral_to_XYZ(values: np.ndarray, observer: str = DEFAULT_OBSERVER) -> np.ndarray:
    """Absolute tristimulus values of spectral radiances (paper eq. 5).

    ``X = K_m Σ_λ x̄(λ) L(λ) Δλ`` (rectangular rule on the working shape).

    Parameters
    ----------
    values : (..., n_λ) float
        Spectral radiance in W sr⁻¹ m⁻² nm⁻¹ on the working shape.

    Returns
    -------
    (..., 3) float64, cd/m²
    """
    return K_m * WORKING_SHAPE.interval * (np.asarray(values, dtype=np.float64) @ cmfs(observer))


def illuminant_spectrum(name: str) -> np.ndarray:
    """Relative SPD of a colour-science illuminant on the working shape, (n_λ,)."""
    if name not in colour.SDS_ILLUMINANTS:
        raise SceneError(
            f"unknown illuminant {name!r}",
            key="design.illuminant",
            expected="a colour-science illuminant name (D50, D65, A, …) or a CSV SPD",
        )
    return np.asarray(colour.SDS_ILLUMINANTS[name].copy().align(WORKING_SHAPE).values, dtype=np.float64)


def scale_to_illuminance(spd: np.ndarray, illuminance: float, observer: str = DEFAULT_OBSERVER) -> np.ndarray:
    """Scale a relative SPD (n_λ,) to spectral irradiance (W m⁻² nm⁻¹) giving ``illuminance`` lux."""
    E_v = spectral_to_XYZ(spd, observer)[1]
    if not E_v > 0:
        raise SceneError(
            "illuminant has no luminous power",
            key="design.illuminant",
            expected="an SPD with energy in the visible range",
        )
    return spd * (illuminance / E_v)


def reflected_XYZ(irradiance: np.ndarray, reflectance: np.ndarray, observer: str = DEFAULT_OBSERVER) -> np.ndarray:
    """XYZ (cd/m²) of a Lambertian surface: ``L = E(λ) m(λ) / π``.

    Parameters
    ----------
    irradiance : (..., n_λ) W m⁻² nm⁻¹
    reflectance : (..., n_λ) 0…1
    """
    return spectral_to_XYZ(np.asarray(irradiance) * np.asarray(reflectance) / np.pi, observer)


@dataclass(frozen=True)
class DesignWhite:
    """The design reference white: a perfect diffuser under the design illuminant.

    Attributes
    ----------
    XYZ_n : (3,) float64, cd/m², with ``Y_n = illuminance / π``.
    irradiance : (n_λ,) float64, W m⁻² nm⁻¹ of the design illuminant.
    """

    XYZ_n: np.ndarray
    irradiance: np.ndarray


def design_white(
    illuminant: str | Spectrum, illuminance: float, observer: str = DEFAULT_OBSERVER, override=None
) -> DesignWhite:
    """Reference white for CIELAB (formats.md, ``[design]``).

    A named illuminant uses colour-science's tabulated chromaticity for the
    observer where one exists (what other tools use); an SPD file uses the
    chromaticity computed from the SPD.
    """
    if isinstance(illuminant, Spectrum):
        spd = illuminant.resampled()
        xy = None
    else:
        spd = illuminant_spectrum(illuminant)
        xy = colour.CCS_ILLUMINANTS.get(observer, {}).get(illuminant)
    E = scale_to_illuminance(spd, illuminance, observer)
    if override is not None:
        XYZ_n = np.asarray(override, dtype=np.float64)
    else:
        Y_n = illuminance / np.pi
        if xy is None:
            XYZ = spectral_to_XYZ(E, observer)
            xy = XYZ[:2] / XYZ.sum()
        x, y = np.asarray(xy, dtype=np.float64)
        XYZ_n = np.array([x / y * Y_n, Y_n, (1 - x - y) / y * Y_n])
    return DesignWhite(XYZ_n, E)


def XYZ_to_Lab(XYZ: np.ndarray, XYZ_n: np.ndarray) -> np.ndarray:
    """CIE 1976 L*a*b* of absolute XYZ (..., 3) against absolute white ``XYZ_n`` (3,)."""
    XYZ_n = np.asarray(XYZ_n, dtype=np.float64)
    return colour.XYZ_to_Lab(np.asarray(XYZ, dtype=np.float64) / XYZ_n[1], colour.XYZ_to_xy(XYZ_n))


def Lab_to_XYZ(Lab: np.ndarray, XYZ_n: np.ndarray) -> np.ndarray:
    """Absolute XYZ (..., 3) of CIE 1976 L*a*b* against absolute white ``XYZ_n``."""
    XYZ_n = np.asarray(XYZ_n, dtype=np.float64)
    return colour.Lab_to_XYZ(np.asarray(Lab, dtype=np.float64), colour.XYZ_to_xy(XYZ_n)) * XYZ_n[1]


def delta_E(Lab_1: np.ndarray, Lab_2: np.ndarray, method: str = "CIE 1976") -> np.ndarray:
    """Colour difference, ``"CIE 1976"`` (ΔE*ab, default) or ``"CIE 2000"``; shape (...,)."""
    return colour.delta_E(Lab_1, Lab_2, method=method)


def lightness_adjust(L: np.ndarray, S_g: float, A_g: float, mean: float | None = None) -> np.ndarray:
    """Eq. 6: ``L'* = (L* − mean L*) · S_g + mean L* + A_g`` over the valid pixels (n,).

    ``mean`` is the mean L* of the image when ``L`` holds its distinct values
    rather than every pixel's (default: the NaN-mean of ``L``).
    """
    L = np.asarray(L, dtype=np.float64)
    if mean is None:
        mean = np.nanmean(L) if L.size else 0.0
    return (L - mean) * S_g + mean + A_g
