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


def _on_working_shape(table, name: str, what: str, key: str, expected: str) -> np.ndarray:
    """colour-science's ``table[name]`` aligned to the working shape, float64 (n_λ,) or (n_λ, k);
    a :class:`SceneError` naming ``key`` when the table has no ``name``."""
    if name not in table:
        raise SceneError(f"unknown {what} {name!r}", key=key, expected=expected)
    return np.asarray(table[name].copy().align(WORKING_SHAPE).values, dtype=np.float64)


@lru_cache(maxsize=8)
def _cmfs(observer: str) -> np.ndarray:
    values = _on_working_shape(
        colour.MSDS_CMFS,
        observer,
        "observer",
        "observer",
        "a colour-science CMFS name, e.g. 'CIE 1931 2 Degree Standard Observer'",
    )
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
    return _on_working_shape(
        colour.SDS_ILLUMINANTS,
        name,
        "illuminant",
        "design.illuminant",
        "a colour-science illuminant name (D50, D65, A, …) or a CSV SPD",
    )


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
    XYZ_n : (3,) float64, cd/m², with ``Y_n = illuminance / π``; with an
        adaptation, the adapted-to white at the same Y_n.
    irradiance : (n_λ,) float64, W m⁻² nm⁻¹ of the design illuminant.
    adaptation : (3, 3) float64 CAT16 matrix carrying XYZ under the design
        illuminant to the corresponding colours under ``XYZ_n``, or None.
    description : what reports name, e.g. ``"D50 at 150 lx"`` or
        ``"room light (ambient.irradiance) at 20.3 lx, CAT16 to D50"``.
    """

    XYZ_n: np.ndarray
    irradiance: np.ndarray
    adaptation: np.ndarray | None = None
    description: str = ""

    def adapted(self, XYZ: np.ndarray) -> np.ndarray:
        """XYZ (..., 3) under the design illuminant as the adapted observer's corresponding colours."""
        XYZ = np.asarray(XYZ, dtype=np.float64)
        return XYZ if self.adaptation is None else XYZ @ self.adaptation.T


def _white_xy(illuminant: str | Spectrum, observer: str) -> tuple[np.ndarray, np.ndarray]:
    """Relative SPD (n_λ,) and chromaticity xy (2,) of a named illuminant or an SPD.

    A named illuminant uses colour-science's tabulated chromaticity for the
    observer where one exists (what other tools use); an SPD its own.
    """
    if isinstance(illuminant, Spectrum):
        spd, xy = illuminant.resampled(), None
    else:
        spd = illuminant_spectrum(illuminant)
        xy = colour.CCS_ILLUMINANTS.get(observer, {}).get(illuminant)
    if xy is None:
        XYZ = spectral_to_XYZ(spd, observer)
        if not XYZ.sum() > 0:
            raise SceneError(
                "illuminant has no luminous power", key="design.illuminant", expected="an SPD with visible energy"
            )
        xy = XYZ[:2] / XYZ.sum()
    return spd, np.asarray(xy, dtype=np.float64)


def _xy_to_XYZ(xy: np.ndarray, Y: float) -> np.ndarray:
    x, y = xy
    return np.array([x / y * Y, Y, (1 - x - y) / y * Y])


def design_white(
    illuminant: str | Spectrum,
    illuminance: float | None,
    observer: str = DEFAULT_OBSERVER,
    override=None,
    adapt_to: str | Spectrum | None = None,
    label: str | None = None,
) -> DesignWhite:
    """Reference white for CIELAB (formats.md, ``[design]``).

    illuminant : a colour-science name or an SPD; ``illuminance`` lx scales
        it (None: an SPD in absolute W m⁻² nm⁻¹ keeps its own level)
    override : (3,) absolute reference white, cd/m², instead of the illuminant's
    adapt_to : the white the observer is adapted to (name or SPD): desired
        colours are carried there with CAT16 (full adaptation, von Kries form
        with the CAT16 sharpened cone space, colour-science), and CIELAB is
        taken against it at the same Y_n
    label : the illuminant's name in ``description`` (default: its name or source)
    """
    spd, xy = _white_xy(illuminant, observer)
    if illuminance is None:
        illuminance = float(spectral_to_XYZ(spd, observer)[1])
    E = scale_to_illuminance(spd, illuminance, observer)
    Y_n = illuminance / np.pi
    source_white = np.asarray(override, dtype=np.float64) if override is not None else _xy_to_XYZ(xy, Y_n)
    name = label or (illuminant if isinstance(illuminant, str) else illuminant.source)
    description = f"{name} at {illuminance:.4g} lx"
    if adapt_to is None:
        return DesignWhite(source_white, E, None, description)
    _, xy_adapted = _white_xy(adapt_to, observer)
    XYZ_n = _xy_to_XYZ(xy_adapted, source_white[1])
    M = colour.adaptation.matrix_chromatic_adaptation_VonKries(
        source_white / source_white[1], XYZ_n / XYZ_n[1], transform="CAT16"
    )
    to = adapt_to if isinstance(adapt_to, str) else adapt_to.source
    return DesignWhite(XYZ_n, E, np.asarray(M, dtype=np.float64), f"{description}, CAT16 to {to}")


def XYZ_to_Lab(XYZ: np.ndarray, XYZ_n: np.ndarray) -> np.ndarray:
    """CIE 1976 L*a*b* of absolute XYZ (..., 3) cd/m² against absolute white ``XYZ_n`` (3,) cd/m².

    >>> round(float(XYZ_to_Lab(np.array([47.5, 50.0, 54.4]), np.array([95.0, 100.0, 108.8]))[0]), 2)
    76.07
    """
    XYZ_n = np.asarray(XYZ_n, dtype=np.float64)
    return colour.XYZ_to_Lab(np.asarray(XYZ, dtype=np.float64) / XYZ_n[1], colour.XYZ_to_xy(XYZ_n))


def Lab_to_XYZ(Lab: np.ndarray, XYZ_n: np.ndarray) -> np.ndarray:
    """Absolute XYZ (..., 3) cd/m² of CIE 1976 L*a*b* (..., 3) against absolute white ``XYZ_n`` (3,) cd/m².

    >>> Lab_to_XYZ(np.array([100.0, 0.0, 0.0]), np.array([95.0, 100.0, 108.8])).round(6).tolist()
    [95.0, 100.0, 108.8]
    """
    XYZ_n = np.asarray(XYZ_n, dtype=np.float64)
    return colour.Lab_to_XYZ(np.asarray(Lab, dtype=np.float64), colour.XYZ_to_xy(XYZ_n)) * XYZ_n[1]


def delta_E(Lab_1: np.ndarray, Lab_2: np.ndarray, method: str = "CIE 1976") -> np.ndarray:
    """Colour difference, ``"CIE 1976"`` (ΔE*ab, default) or ``"CIE 2000"``; shape (...,)."""
    return colour.delta_E(Lab_1, Lab_2, method=method)


def lightness_adjust(L: np.ndarray, S_g: float, A_g: float, mean: float | None = None) -> np.ndarray:
    """Eq. 6: ``L'* = (L* − mean L*) · S_g + mean L* + A_g`` over the valid pixels (n,).

    ``mean`` is the mean L* of the image when ``L`` holds its distinct values
    rather than every pixel's (default: the NaN-mean of ``L``).

    >>> lightness_adjust(np.array([40.0, 60.0]), S_g=1.5, A_g=2.0).tolist()
    [37.0, 67.0]
    """
    L = np.asarray(L, dtype=np.float64)
    if mean is None:
        mean = np.nanmean(L) if L.size else 0.0
    return (L - mean) * S_g + mean + A_g
