"""SpectralLUT: a projector's measured spectral 3D LUT on its drive grid (formats.md,
"Spectral LUT measurement"), as :func:`colorstation.io.ti3.load_lut` builds it."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from colorstation.colorimetry import DEFAULT_OBSERVER, spectral_to_XYZ
from colorstation.spectra import WAVELENGTHS


@dataclass(frozen=True, eq=False)
class SpectralLUT:
    """A measured spectral 3D LUT on a rectilinear drive grid (arrays read-only).

    Attributes
    ----------
    nodes : tuple of 3 (N_c,) float64
        Drive values 0…1 per channel R, G, B, strictly increasing, from 0 to 1.
    radiance : (N_r, N_g, N_b, n_λ) float64
        Spectral radiance at the measurement pixel, W sr⁻¹ m⁻² nm⁻¹, on
        ``WORKING_SHAPE``; repeats averaged.
    XYZ_file : (N_r, N_g, N_b, 3) float64 or None
        The file's XYZ columns (cd/m²), repeats averaged.
    repeats : (N_r, N_g, N_b) int64
        Readings per node.
    spread : (N_r, N_g, N_b) float64
        Relative standard deviation of Y over the repeats (of the spectral
        integral when the file has no XYZ); 0 where measured once.
    measurement_pixel : (u, v) or None
        Projector pixel p of the measurement (``MEASUREMENT_PIXEL``).
    keywords : dict[str, str]
        Header keywords of the file.
    source : str
        The file.
    warnings : tuple[str, ...]
        Repeats averaged, XYZ/spectrum disagreement.
    observer : str
        CMFS used for :attr:`XYZ` and the XYZ check.
    xyz_agreement : float or None
        ``max ‖XYZ_file − XYZ(radiance)‖ / (Y_n + 0.2·Y_max)`` over the nodes;
        ≤ 0.01 is within tolerance. None without XYZ columns.
    extra_rgb : (m, 3) float64, extra_radiance : (m, n_λ) float64
        Readings off the grid (extra ramp steps, mixed colours of a sparse
        plan), drive values 0…1 and radiance as ``radiance``; used by the
        LUT model (colorstation.lut.model), not by the grid's inversion.
    """

    nodes: tuple[np.ndarray, np.ndarray, np.ndarray]
    radiance: np.ndarray
    XYZ_file: np.ndarray | None
    repeats: np.ndarray
    spread: np.ndarray
    measurement_pixel: tuple[float, float] | None
    keywords: dict[str, str]
    source: str
    warnings: tuple[str, ...]
    observer: str = DEFAULT_OBSERVER
    xyz_agreement: float | None = None
    extra_rgb: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    extra_radiance: np.ndarray = field(default_factory=lambda: np.zeros((0, WAVELENGTHS.size)))

    @property
    def shape(self) -> tuple[int, int, int]:
        """Grid size (N_r, N_g, N_b)."""
        return self.radiance.shape[:3]

    @cached_property
    def XYZ(self) -> np.ndarray:
        """Absolute XYZ of each node from its spectrum, (N_r, N_g, N_b, 3) cd/m², read-only."""
        XYZ = spectral_to_XYZ(self.radiance, self.observer)
        XYZ.setflags(write=False)
        return XYZ
