"""A projector whose output falls off across its image, a little differently per wavelength.

Real projectors give 70–85 % of the centre's light in the corners (lens
vignetting, lamp and integrator), and the lens transmits the blue end a
little less off-axis. The model multiplies a :class:`ProjectorModel`'s
``L_c(I, λ)`` by

    v(q, λ) = c(λ) ** s(q),   s(q) = |q − o|² / |corner − o|²,

where o is the optical centre (projectors are built with the lens axis near
the bottom edge of the image, so the top corners fall off most) and c(λ) the
top corners' share, ``corner`` at 555 nm, ``corner − tilt`` at 380 nm and
``corner + tilt`` at 780 nm. v is not a polynomial, so the engine's surface fit
is tested for what it is: an approximation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colorstation.errors import ColorstationError
from colorstation.simulate.physics import instrument_noise, radiance_on_surface
from colorstation.simulate.projector import ProjectorModel
from colorstation.spectra import WAVELENGTHS


@dataclass(frozen=True)
class Vignetting:
    """v(q, λ) of a width × height image; ``centre`` (u, v) the optical centre in pixels."""

    width: int
    height: int
    corner: float = 0.72
    tilt: float = 0.03
    centre: tuple[float, float] | None = None

    def __post_init__(self):
        low, high = self.corner - self.tilt, self.corner + self.tilt
        if not (0 < low <= high <= 1):
            raise ColorstationError(
                f"corner {self.corner} ± tilt {self.tilt} leaves (0, 1]",
                key="corner",
                expected="0 < corner − tilt and corner + tilt ≤ 1",
            )

    @property
    def optical_centre(self) -> np.ndarray:
        if self.centre is not None:
            return np.asarray(self.centre, dtype=np.float64)
        return np.array([(self.width - 1) / 2, 0.9 * (self.height - 1)])

    def corner_share(self) -> np.ndarray:
        """c(λ) (n_λ,): the top corners' share of the centre's light."""
        return np.interp(
            WAVELENGTHS, [380.0, 555.0, 780.0], [self.corner - self.tilt, self.corner, self.corner + self.tilt]
        )

    def __call__(self, pixels) -> np.ndarray:
        """v (n, n_λ) at pixels (n, 2) (u, v)."""
        p = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        o = self.optical_centre
        reach = max(np.sum((np.array([0.0, 0.0]) - o) ** 2), np.sum((np.array([self.width - 1.0, 0.0]) - o) ** 2))
        s = np.sum((p - o) ** 2, axis=1) / reach
        return self.corner_share()[None, :] ** s[:, None]


@dataclass(frozen=True)
class FalloffProjector:
    """A :class:`ProjectorModel` seen through :class:`Vignetting`."""

    model: ProjectorModel
    vignetting: Vignetting

    def lens_radiance(self, rgb, pixels) -> np.ndarray:
        """``L_c(I, λ) · v(q, λ)`` (n, n_λ) for drive values (n, 3) at pixels (n, 2) or one pixel (2,)."""
        L = self.model.lens_radiance(rgb)
        v = self.vignetting(pixels)
        return L * (v if len(v) == len(L) else np.broadcast_to(v[0], L.shape))

    def at(self, pixels) -> _AtPixels:
        """The projector as seen at fixed pixels, usable wherever a ProjectorModel is (``simulate.physics``)."""
        return _AtPixels(self, np.asarray(pixels, dtype=np.float64).reshape(-1, 2))


@dataclass(frozen=True)
class _AtPixels:
    projector: FalloffProjector
    pixels: np.ndarray

    def lens_radiance(self, rgb) -> np.ndarray:
        return self.projector.lens_radiance(rgb, self.pixels)


def simulated_uniformity(
    projector: FalloffProjector,
    pixels,
    rgb,
    distance,
    cos_incidence,
    reflectance,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Spectroradiometer readings (n, n_λ) of spots lit by pixels (n, 2) at drives (n, 3) on a wall.

    distance, cos_incidence (n,) as the uniformity file's; reflectance (n_λ,);
    ``noise`` relative, as :func:`colorstation.simulate.physics.instrument_noise` (needs ``rng``).
    """
    L = radiance_on_surface(projector.at(pixels), rgb, distance, cos_incidence, reflectance)
    if noise > 0:
        if rng is None:
            raise ColorstationError("noise needs a random generator", key="rng", expected="np.random.default_rng(seed)")
        L = instrument_noise(L, noise, rng)
    return L


class SimulatedSpotDisplay:
    """A :class:`colorstation.measure.uniformity_session.SpotDisplay` lighting a simulated instrument.

    simulator : gets the spot's radiance through ``set_spectrum``; projector : FalloffProjector;
    geometry : {(u, v): (distance, cos_incidence)} of the wall at each pixel; reflectance (n_λ,).
    """

    def __init__(self, simulator, projector: FalloffProjector, geometry: dict, reflectance: np.ndarray):
        self.simulator = simulator
        self.projector = projector
        self.geometry = geometry
        self.reflectance = reflectance

    def show_spot(self, pixel, rgb) -> None:
        d, cos = self.geometry[tuple(pixel)]
        L = radiance_on_surface(
            self.projector.at(pixel), np.asarray(rgb, dtype=np.float64)[None], d, cos, self.reflectance
        )[0]
        self.simulator.set_spectrum(WAVELENGTHS, L)
