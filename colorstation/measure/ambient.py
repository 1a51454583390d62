"""Room light from a reading of the white tile: the scene's ``[ambient]`` irradiance, and its drift.

With every projector black, a spectroradiometer aimed at a diffuse (Lambertian)
tile of reflectance ρ(λ) whose normal is ``n`` reads ``L(λ) = ρ(λ) E(n, λ) / π``
(W sr⁻¹ m⁻² nm⁻¹). The scene's ambient model (formats.md, ``[ambient]``) is
``E(n) = E_up(λ) · w(n)`` with ``w(n) = (1 + n·up)/2 + floor_ratio · (1 − n·up)/2``,
so the irradiance on a surface facing ``up`` is

    E_up(λ) = π L(λ) / (ρ(λ) · w(n))        (w = 1 for a tile facing ``up``)

The drift rule compares two E_up spectra through what reviewers see: the white
tile's CIELAB under each (against the scene's design reference white); the room
has drifted when their ΔE*ab exceeds a threshold (default 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colorstation.colorimetry import DEFAULT_OBSERVER, XYZ_to_Lab, delta_E, reflected_XYZ, spectral_to_XYZ
from colorstation.errors import MeasurementError

MIN_TILE_REFLECTANCE = 0.05
"""Below this, dividing by the tile's reflectance amplifies the instrument's noise without bound."""

MIN_WEIGHT = 0.05
"""A tile facing so far from ``up`` that it sees less than 5 % of E_up says nothing reliable about it."""

DRIFT_THRESHOLD = 1.0
"""ΔE*ab of the white tile between the scene's room light and a new reading that counts as a drift."""


def irradiance_from_tile(radiance, reflectance, weight: float = 1.0, *, source: str = "") -> np.ndarray:
    """E_up (n_λ,) W m⁻² nm⁻¹ from the tile's radiance (n_λ,) W sr⁻¹ m⁻² nm⁻¹ and reflectance (n_λ,) 0…1.

    ``weight`` is w(n) of the tile's facing (1 when it faces ``up``; ``AmbientSpec.weight``):
    ``E_up = π L / (ρ w)``. Negative readings (noise on a dark band) become 0.
    """
    L = np.asarray(radiance, dtype=np.float64)
    rho = np.asarray(reflectance, dtype=np.float64)
    if rho.min() < MIN_TILE_REFLECTANCE:
        raise MeasurementError(
            f"tile reflectance is {rho.min():.3f} at {_worst_band(rho)} nm",
            file=source or None,
            key="--tile",
            expected=f"a white tile: reflectance ≥ {MIN_TILE_REFLECTANCE} at every wavelength 380–780 nm",
        )
    if weight < MIN_WEIGHT:
        raise MeasurementError(
            f"the tile sees {weight:.1%} of the light on an upward surface",
            key="--facing",
            expected="a tile facing the scene's [ambient] up (or a room with floor_ratio > 0)",
        )
    return np.clip(np.pi * L / (rho * weight), 0.0, None)


def tile_radiance(irradiance_up, reflectance, weight: float = 1.0) -> np.ndarray:
    """The inverse: radiance (n_λ,) W sr⁻¹ m⁻² nm⁻¹ of the tile in a room of E_up (n_λ,), ``ρ E_up w / π``."""
    return np.asarray(reflectance, dtype=np.float64) * np.asarray(irradiance_up, dtype=np.float64) * weight / np.pi


def _worst_band(rho: np.ndarray) -> int:
    from colorstation.spectra import WAVELENGTHS

    return int(WAVELENGTHS[int(np.argmin(rho))]) if rho.size == WAVELENGTHS.size else int(np.argmin(rho))


def illuminance(irradiance, observer: str = DEFAULT_OBSERVER) -> float:
    """Illuminance (lx) of an irradiance (n_λ,) W m⁻² nm⁻¹."""
    return float(spectral_to_XYZ(np.asarray(irradiance, dtype=np.float64), observer)[1])


@dataclass(frozen=True)
class RoomDrift:
    """How far a new room reading is from the scene's.

    delta_E : ΔE*ab of the white tile under the two rooms; lux_before, lux_now : illuminance of E_up;
    threshold : the ΔE*ab the rule allows; drifted : delta_E > threshold.
    """

    delta_E: float
    lux_before: float
    lux_now: float
    threshold: float

    @property
    def drifted(self) -> bool:
        return self.delta_E > self.threshold

    def describe(self) -> str:
        verdict = "drifted" if self.drifted else "within"
        return (
            f"room light {verdict}: white tile ΔE*ab {self.delta_E:.2f} (threshold {self.threshold:g}), "
            f"{self.lux_before:.3g} lx → {self.lux_now:.3g} lx"
        )


def room_drift(
    before,
    now,
    reflectance,
    XYZ_n,
    threshold: float = DRIFT_THRESHOLD,
    observer: str = DEFAULT_OBSERVER,
) -> RoomDrift:
    """The drift rule: the white tile (reflectance (n_λ,)) under E_up ``before`` and ``now`` (n_λ,) W m⁻² nm⁻¹.

    CIELAB against ``XYZ_n`` (3,) cd/m², the scene's design reference white, so the
    figure is in the same units as every other ΔE of the review.
    """
    if not threshold >= 0:
        raise MeasurementError(f"drift threshold {threshold}", key="threshold", expected="a ΔE*ab ≥ 0")
    Lab = [XYZ_to_Lab(reflected_XYZ(E, reflectance, observer), XYZ_n) for E in (before, now)]
    return RoomDrift(
        float(delta_E(Lab[0], Lab[1])), illuminance(before, observer), illuminance(now, observer), float(threshold)
    )


def scene_line(path) -> str:
    """The line to put in the scene's ``[ambient]`` table for the irradiance file ``path``."""
    return f'[ambient] irradiance = "{path}"'
