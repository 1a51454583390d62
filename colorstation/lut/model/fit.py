"""The projector model fitted to LUT readings: additive ramps, white segment, residual correction.

For drive values ``d`` (n, 3) and linear light ``u_c = t_c(d_c)`` the model is

    L(d, λ) = A(d, λ) + w_p(u) · W(λ) + E(u, λ),

``A`` the additive prediction from the ramps (:mod:`.ramps`: tone curves,
crosstalk, drift with drive), ``w_p(u) = (mean_c u_c^(−p))^(−1/p)`` the
smooth minimum of the three channels that drives a DLP colour wheel's white
(clear) segment, ``W`` its spectrum (linear least squares for each candidate
``p``, the best ``p`` kept; ``p = ∞`` is min(u)), and ``E`` a thin-plate
spline in ``u`` through what is left at every reading, so that the model
passes through each reading (within ``smoothing``). Every reading is used:
any rectilinear grid, extra ramp steps, off-grid colours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import RBFInterpolator

from colorstation.colorimetry import spectral_to_XYZ
from colorstation.lut.model.ramps import Ramps

# Candidate exponents of the smooth minimum; inf is the hard minimum.
WHITE_EXPONENTS = (1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, np.inf)


def smooth_min(u: np.ndarray, p: float) -> np.ndarray:
    """Power mean of exponent −p of (n, 3) values ≥ 0, (n,); 0 where any is 0; min() for p = ∞."""
    lo = u.min(axis=1)
    if np.isinf(p):
        return np.maximum(lo, 0.0)
    safe = np.where(lo > 0, lo, 1.0)
    ratio = safe[:, None] / np.where(u > 0, u, 1.0)
    return np.where(lo > 0, safe * np.mean(ratio**p, axis=1) ** (-1 / p), 0.0)


@dataclass(frozen=True)
class ProjectorFit:
    """A fitted projector: spectral radiance at any drive value.

    ramps : the per-channel ramps; p : white-segment exponent; white : (n_λ,) W(λ) (zeros when not
    supported by the data); correction : RBF of the residual (n_λ outputs) in u, or None.
    model_residual : (n,) relative XYZ residual of the physical part (A + w·W) at each reading.
    """

    ramps: Ramps
    p: float
    white: np.ndarray
    correction: RBFInterpolator | None
    model_residual: np.ndarray

    def physical(self, rgb: np.ndarray) -> np.ndarray:
        """A + w_p · W (no residual correction), (n, n_λ) for drive values (n, 3)."""
        rgb = np.clip(np.asarray(rgb, dtype=np.float64), 0.0, 1.0)
        u = self.ramps.linear(rgb)
        return self.ramps.additive(rgb) + smooth_min(u, self.p)[:, None] * self.white

    def radiance(self, rgb: np.ndarray) -> np.ndarray:
        """Modelled radiance (n, n_λ), the readings' unit, for drive values (n, 3) 0…1."""
        rgb = np.clip(np.asarray(rgb, dtype=np.float64), 0.0, 1.0)
        out = self.physical(rgb)
        if self.correction is not None:
            out += self.correction(self.ramps.linear(rgb))
        return out


def fit_projector(
    rgb: np.ndarray, spectra: np.ndarray, observer: str, smoothing: float = 0.0, correct: bool = True
) -> ProjectorFit:
    """Fit the model to readings.

    Parameters
    ----------
    rgb : (n, 3) drive values 0…1; the three ramps (two channels at 0) must reach 0 and 1
    spectra : (n, n_λ) radiance of each reading (any consistent unit)
    observer : CMFS for the luminance of the tone curves and the XYZ residuals
    smoothing : RBF smoothing of the residual correction (0: exact through every reading)
    correct : fit the residual correction (False: the physical part only)
    """
    rgb = np.clip(np.asarray(rgb, dtype=np.float64), 0.0, 1.0)
    spectra = np.asarray(spectra, dtype=np.float64)
    ramps = Ramps.fit(rgb, spectra)
    u = ramps.linear(rgb)
    rest = spectra - ramps.additive(rgb)
    best = None
    for p in WHITE_EXPONENTS:
        w = smooth_min(u, p)
        norm = float(w @ w)
        white = (w @ rest) / norm if norm > 0 else np.zeros(spectra.shape[1])
        cost = float(np.sum((rest - w[:, None] * white) ** 2))
        if best is None or cost < best[0]:
            best = (cost, p, white)
    _, p, white = best
    if not np.any(spectral_to_XYZ(white, observer)[1:2] > 0):
        white = np.zeros_like(white)  # no white segment: a negative "white" is not physics
    left = rest - smooth_min(u, p)[:, None] * white
    XYZ = spectral_to_XYZ(spectra, observer)
    XYZ_left = spectral_to_XYZ(left, observer)
    scale = np.maximum(XYZ[:, 1], 1e-3 * XYZ[:, 1].max())
    model_residual = np.linalg.norm(XYZ_left, axis=1) / scale
    correction = None
    if correct and len(rgb) >= 5:
        correction = RBFInterpolator(u, left, kernel="thin_plate_spline", degree=1, smoothing=smoothing)
    return ProjectorFit(ramps, p, white, correction, model_residual)
