"""Per-pixel, per-wavelength falloff of a projector's output (docs/method.md, "Uniformity").

The paper measures pixel p and takes every pixel's light to be the same.
A uniformity file measures spots across the image; each spot's radiance
carried back to the lens (eq. 3 per spot) gives the radiant intensity
``I(q, λ)`` of pixel q. The falloff relative to p is the spectral ratio

    r(q, λ) = I(q, λ) / I(p, λ),        r(p, λ) = 1,

a property of the optics (lens vignetting, lamp and integrator), so the
same for every drive: rows of any drive are pooled per wavelength, each
divided by the same drive's intensity at p. ``r`` is a polynomial of total
degree ≤ 4 in the normalised pixel coordinates, one per wavelength band,
fitted by least squares weighted by the light measured (``fit_falloff``).

Pixel q of material k then shows ``g(q) · ∫ cmf · L_c(I, λ) r(q, λ) m_k(λ) dλ``.
That is a different LUT per pixel; it is taken as a 3 × 3 matrix on LUT_k,

    LUT_k(q, I) ≈ M_k(q) · LUT_k(I),

fitted over all LUT nodes (relative error weighting). M_k is exact for a
spectrally flat falloff and for an additive projector with constant primary
chromaticities; otherwise the error is of second order in the falloff's
colour shift (docs/performance.md has the measured figure). Because ``r`` is
linear in the polynomial's coefficients, so is M_k: ``M_k(q) = Σ_t V_t(q) A_kt``
with V_t the polynomial terms, and each A_kt is fitted once per material.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colorstation.colorimetry import spectral_to_XYZ
from colorstation.errors import MeasurementError
from colorstation.io.uniformity import UniformityMeasurement
from colorstation.lut.transport import MIN_MEASUREMENT_REFLECTANCE

MAX_DEGREE = 4
"""Total degree of the falloff surfaces: a radial r² + r⁴ vignetting law, off-centre, is of degree 4."""
SAME_PIXEL = 0.5
"""Rows within this many pixels of the measurement pixel are taken at it."""
SAME_DRIVE = 1e-4
"""Drive values (0…1) closer than this are the same drive."""
WEAK_BAND = 1e-6
"""A band whose light is below this share of the brightest band carries no falloff information."""
NODE_WEIGHT_FLOOR = 0.02
"""M_k is fitted on relative errors, with nodes darker than this share of the brightest as this dark."""


def radiant_intensity(measurement: UniformityMeasurement, reflectance: np.ndarray) -> np.ndarray:
    """Eq. 3 per spot: I(q, λ) = L(q, λ) · π d² / (cos θ · m(λ)), (n, n_λ) W sr⁻¹ nm⁻¹ · (scene unit)²."""
    m = np.maximum(np.asarray(reflectance, dtype=np.float64), MIN_MEASUREMENT_REFLECTANCE)
    scale = np.pi * measurement.distance**2 / measurement.cos_incidence
    return measurement.radiance * scale[:, None] / m


def _terms(degree: int) -> list[tuple[int, int]]:
    return [(i, d - i) for d in range(degree + 1) for i in range(d, -1, -1)]


def _degree(n_pixels: int) -> int:
    """Highest degree ≤ MAX_DEGREE whose terms the distinct pixels over-determine."""
    degree = 0
    while degree < MAX_DEGREE and len(_terms(degree + 1)) < n_pixels:
        degree += 1
    return degree


@dataclass(frozen=True)
class SpectralFalloff:
    """r(q, λ) = Σ_t V_t(q) C[t, λ] over the image of a width × height projector.

    C : (T, n_λ) coefficients of the polynomial terms ``terms`` in
    x = (u − cx)/half_width, y = (v − cy)/half_height (image centre, edges at ±1).
    residual : (n_λ,) rms of the fit's relative residual per band (0 where unfitted)
    """

    width: int
    height: int
    degree: int
    C: np.ndarray
    residual: np.ndarray

    @property
    def terms(self) -> list[tuple[int, int]]:
        return _terms(self.degree)

    @property
    def powers(self) -> np.ndarray:
        """(T, 2) int64 exponents (i, j) of the terms x^i y^j."""
        return np.array(self.terms, dtype=np.int64).reshape(-1, 2)

    @property
    def x_scale(self) -> np.ndarray:
        """(offset, half width): x = (u − offset) / half width."""
        return np.array([(self.width - 1) / 2, self.width / 2])

    @property
    def y_scale(self) -> np.ndarray:
        return np.array([(self.height - 1) / 2, self.height / 2])

    def basis(self, pixels: np.ndarray) -> np.ndarray:
        """V (n, T) of pixel coordinates (n, 2) (u, v)."""
        p = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        x = (p[:, 0] - self.x_scale[0]) / self.x_scale[1]
        y = (p[:, 1] - self.y_scale[0]) / self.y_scale[1]
        return np.stack([x**i * y**j for i, j in self.terms], axis=1)

    def ratio(self, pixels: np.ndarray) -> np.ndarray:
        """r(q, λ) (n, n_λ) at pixels (n, 2)."""
        return self.basis(pixels) @ self.C


def _fit_bands(V: np.ndarray, target: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Per band, least squares of V @ c ≈ target weighted by ``weight``: (n, T), (n, n_λ) → (T, n_λ)."""
    C = np.zeros((V.shape[1], target.shape[1]))
    for band in range(target.shape[1]):
        w = weight[:, band]
        C[:, band] = np.linalg.lstsq(V * w[:, None], target[:, band] * w, rcond=None)[0]
    return C


def fit_falloff(
    measurement: UniformityMeasurement,
    reflectance: np.ndarray,
    measurement_pixel: tuple[float, float],
    width: int,
    height: int,
) -> SpectralFalloff:
    """Fit r(q, λ) to a uniformity measurement (see the module docstring).

    Each drive's intensity at p comes from its rows at p (within SAME_PIXEL),
    else from a per-drive fit evaluated at p. Raises MeasurementError when
    there are too few pixels, or no drive can be referred to p.
    """
    source = measurement.source
    I = radiant_intensity(measurement, reflectance)
    pixel = measurement.pixel
    distinct = np.unique(np.round(pixel, 3), axis=0)
    if len(distinct) < 3:
        raise MeasurementError(
            f"the uniformity file has {len(distinct)} distinct pixels",
            file=source,
            key="PIXEL_U, PIXEL_V",
            expected="spots at 3 pixels or more (e.g. a 5 × 5 lattice and the MEASUREMENT_PIXEL)",
        )
    probe = SpectralFalloff(width, height, _degree(len(distinct)), np.zeros((1, 1)), np.zeros(1))
    V = probe.basis(pixel)
    p = np.asarray(measurement_pixel, dtype=np.float64)
    at_p = np.linalg.norm(pixel - p, axis=1) <= SAME_PIXEL
    drive_keys = np.round(measurement.rgb / SAME_DRIVE).astype(np.int64)
    _, group = np.unique(drive_keys, axis=0, return_inverse=True)
    group = group.ravel()
    reference = np.zeros_like(I)
    usable = np.zeros(len(I), dtype=bool)
    for d in np.unique(group):
        rows = group == d
        if np.any(rows & at_p):
            S = I[rows & at_p].mean(axis=0)
        elif len(np.unique(np.round(pixel[rows], 3), axis=0)) > len(probe.terms):
            S = probe.basis(p[None]) @ _fit_bands(V[rows], I[rows], np.ones_like(I[rows]))
            S = S[0]
        else:
            continue
        reference[rows] = np.maximum(S, 0.0)
        usable[rows] = True
    if not usable.any():
        raise MeasurementError(
            f"no drive of the uniformity file is measured at the MEASUREMENT_PIXEL {tuple(p)}",
            file=source,
            key="PIXEL_U, PIXEL_V",
            expected="rows at the LUT's MEASUREMENT_PIXEL, or each drive at enough pixels to fit",
        )
    S, Iu, Vu = reference[usable], I[usable], V[usable]
    strength = np.sqrt(np.sum(S**2, axis=0))
    strong = strength > WEAK_BAND * strength.max()
    # minimise Σ (S_d r(q) − I)²: the ratio weighted by the light of its drive
    ratio = np.where(S > 0, Iu / np.where(S > 0, S, 1.0), 1.0)
    C = _fit_bands(Vu, ratio, S)
    good = np.flatnonzero(strong)
    nearest = good[np.argmin(np.abs(np.arange(C.shape[1])[:, None] - good[None, :]), axis=1)]
    C = C[:, nearest]  # a band without light takes its nearest lit band's falloff
    C = C / (probe.basis(p[None]) @ C)  # r(p, λ) = 1 exactly
    weight = np.maximum(np.sum(S**2, axis=0), np.finfo(float).tiny)
    residual = np.where(strong, np.sqrt(np.sum(((Vu @ C - ratio) * S) ** 2, axis=0) / weight), 0.0)
    return SpectralFalloff(width, height, probe.degree, C, residual)


@dataclass(frozen=True)
class MaterialFalloff:
    """M_k(q) = Σ_t V_t(q) A[t] of one material; A : (T, 3, 3)."""

    falloff: SpectralFalloff
    A: np.ndarray

    def matrices(self, pixels: np.ndarray) -> np.ndarray:
        """M_k (n, 3, 3) at pixels (n, 2): LUT_k(q, I) ≈ M_k(q) · LUT_k(I)."""
        V = self.falloff.basis(pixels)
        return (V @ self.A.reshape(len(self.A), 9)).reshape(-1, 3, 3)


def material_falloff(
    falloff: SpectralFalloff,
    L_c: np.ndarray,
    reflectance: np.ndarray,
    observer: str,
    calibration: np.ndarray | None = None,
) -> MaterialFalloff:
    """The A_kt of material k, fitted over the LUT's nodes.

    L_c : (N_r, N_g, N_b, n_λ) lens radiance (eq. 3); reflectance (n_λ,) m_k;
    calibration : (N_r, N_g, N_b, 3) or None, as in ``transport.material_lut``.
    """
    L = L_c.reshape(-1, L_c.shape[-1]) * reflectance
    cal = np.ones((len(L), 3)) if calibration is None else calibration.reshape(-1, 3)
    X = spectral_to_XYZ(L, observer) * cal  # (N, 3) LUT_k
    Y = np.stack([spectral_to_XYZ(L * c, observer) * cal for c in falloff.C], axis=1)  # (N, T, 3)
    size = np.maximum(np.abs(X[:, 1]), NODE_WEIGHT_FLOOR * np.abs(X[:, 1]).max())
    w = 1.0 / size
    # Y_t ≈ X A_tᵀ for every node: one least-squares problem for all terms at once
    B = np.linalg.lstsq(X * w[:, None], Y.reshape(len(X), -1) * w[:, None], rcond=None)[0]  # (3, T·3)
    A = B.reshape(3, len(falloff.C), 3).transpose(1, 2, 0)
    return MaterialFalloff(falloff, np.ascontiguousarray(A))


def corrected_targets(M: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Eq. 15 with the falloff: M_k(q)⁻¹ · (XYZ_des − XYZ_amb) / g, (n, 3, 3) and (n, 3) → (n, 3)."""
    return np.linalg.solve(M, np.asarray(targets, dtype=np.float64)[..., None])[..., 0]


def falloff_XYZ(M: np.ndarray, LUT_XYZ: np.ndarray) -> np.ndarray:
    """What LUT_k-space values (n, 3) become at their pixels: M_k(q) · LUT_k, (n, 3)."""
    return np.einsum("nij,nj->ni", M, LUT_XYZ)


def luminance_gain(M: np.ndarray, white: np.ndarray) -> np.ndarray:
    """(n,) the scalar part of M_k(q): the Y it gives the LUT's white (3,) over the white's Y."""
    return (M[:, 1, :] @ np.asarray(white, dtype=np.float64)) / white[1]
