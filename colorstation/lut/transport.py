"""Light transport from the one measured pixel to every pixel (paper Sec. 3.2, 4.2).

Done spectrally: the measured radiance L_v(p, I, λ) is carried back to the
lens (eq. 3), giving L_c(I, λ), and forward onto each material k. One XYZ LUT
per material is

    LUT_k(I) = K_m ∫ x̄(λ) L_c(I, λ) m_k(λ) dλ,

so that the colour at pixel q of material k is (eq. 4–5)

    XYZ(q, I) = g(q) · LUT_k(I) + XYZ_amb(q),   g(q) = (−r_qᵀ n_q) / (π d_q²).

This is exact for any number of materials, where the paper's scalar ratio
m(p)/m(q) of eq. 16 is exact only when the materials' spectra are
proportional. Eq. 15 becomes ``XYZ'_des(q) = (XYZ_des(q) − XYZ_amb(q)) / g(q)``,
i.e. the paper's form factor F(q) = 1 / g(q) against LUT_k, and every pixel of
a material is inverted through the same LUT_k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colorstation.colorimetry import reflected_XYZ, spectral_to_XYZ
from colorstation.errors import SceneError
from colorstation.io.spectral_lut import SpectralLUT

# Reflectance below which eq. 3 would divide by almost nothing: a measurement
# surface that dark at some wavelength carries no information there.
MIN_MEASUREMENT_REFLECTANCE = 1e-3
# File XYZ is used to calibrate the spectral integration only where the file
# and the spectra agree this well (relative), i.e. a consistent instrument.
XYZ_CALIBRATION_TOLERANCE = 0.02
# Components below this share of the file's largest value keep ratio 1:
# a ratio of two near-zero numbers is noise.
XYZ_CALIBRATION_FLOOR = 1e-4


@dataclass(frozen=True)
class MeasurementGeometry:
    """Where pixel p met a surface while the LUT was measured (eq. 3).

    distance : d_p in scene units; cos_incidence : −r_pᵀ n_p;
    reflectance : m(p, λ) (n_λ,).
    """

    distance: float
    cos_incidence: float
    reflectance: np.ndarray


def lens_radiance(lut: SpectralLUT, geometry: MeasurementGeometry) -> np.ndarray:
    """Eq. 3: L_c(I, λ) = L_v(p, I, λ) · π · d_p² / ((−r_pᵀ n_p) · m(p, λ)).

    Returns
    -------
    (N_r, N_g, N_b, n_λ) float64, W sr⁻¹ nm⁻¹ · (scene unit)² per unit reflectance.
    """
    if not geometry.cos_incidence > 0:
        raise SceneError(
            "the measurement pixel meets its surface edge-on (cos ≤ 0)",
            key="measurement_pose",
            expected="a surface facing the projector",
        )
    m_p = np.maximum(geometry.reflectance, MIN_MEASUREMENT_REFLECTANCE)
    return lut.radiance * (np.pi * geometry.distance**2 / geometry.cos_incidence) / m_p


def xyz_calibration(lut: SpectralLUT, observer: str) -> np.ndarray:
    """Per-node, per-component ratio of the file's XYZ to the integrated spectra.

    The instrument's own XYZ is the better-integrated value (finer internal
    sampling, its own weighting tables); the spectra supply only the material
    ratio. Used when the two agree within ``XYZ_CALIBRATION_TOLERANCE``;
    otherwise (or without XYZ columns) ones.

    Returns
    -------
    (N_r, N_g, N_b, 3) float64
    """
    ones = np.ones(lut.radiance.shape[:3] + (3,))
    if lut.XYZ_file is None or lut.xyz_agreement is None or lut.xyz_agreement > XYZ_CALIBRATION_TOLERANCE:
        return ones
    XYZ_spec = spectral_to_XYZ(lut.radiance, observer)
    floor = XYZ_CALIBRATION_FLOOR * np.abs(lut.XYZ_file).max()
    usable = (np.abs(XYZ_spec) > floor) & (np.abs(lut.XYZ_file) > floor)
    return np.where(usable, lut.XYZ_file / np.where(usable, XYZ_spec, 1.0), 1.0)


def material_lut(
    L_c: np.ndarray, reflectance: np.ndarray, observer: str, calibration: np.ndarray | None = None
) -> np.ndarray:
    """LUT_k(I) = K_m ∫ cmf · L_c(I, λ) · m_k(λ) dλ (eq. 4–5 at unit form factor).

    Parameters
    ----------
    L_c : (N_r, N_g, N_b, n_λ) from :func:`lens_radiance`
    reflectance : (n_λ,) m_k
    calibration : (N_r, N_g, N_b, 3) from :func:`xyz_calibration`, optional

    Returns
    -------
    (N_r, N_g, N_b, 3) XYZ in cd/m² · (scene unit)²
    """
    XYZ = spectral_to_XYZ(L_c * reflectance, observer)
    return XYZ if calibration is None else XYZ * calibration


def ambient_XYZ(irradiance_up: np.ndarray, reflectance: np.ndarray, observer: str) -> np.ndarray:
    """XYZ (3,) in cd/m² of material k lit by the room's upward irradiance E_up (n_λ,)."""
    return reflected_XYZ(irradiance_up, reflectance, observer)


def form_factor(distance: np.ndarray, cos_incidence: np.ndarray) -> np.ndarray:
    """g(q) = (−r_qᵀ n_q) / (π d_q²), (n,) -> (n,); 1/g is the F(q) of eq. 16 against LUT_k."""
    return np.asarray(cos_incidence) / (np.pi * np.asarray(distance) ** 2)


def transported_targets(XYZ_des: np.ndarray, XYZ_amb: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Eq. 15: targets in LUT_k space, (XYZ_des − XYZ_amb) / g; (n, 3) each, g (n,)."""
    return (np.asarray(XYZ_des) - np.asarray(XYZ_amb)) / np.asarray(g)[:, None]


def on_object_XYZ(LUT_XYZ: np.ndarray, XYZ_amb: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Eq. 4–5: colour on the object of LUT-space values (n, 3): g · LUT + XYZ_amb."""
    return np.asarray(g)[:, None] * np.asarray(LUT_XYZ) + np.asarray(XYZ_amb)
