"""Truth on the object: what a surface point shows and what an instrument reads.

Written from the definitions, independently of :mod:`colorstation.lut.transport`,
so the engine can be checked against it:

- projector light, paper eq. 4: ``L(λ) = L_c(I, λ) · c · m(λ) / (π d²)``;
- room light, docs/formats.md ``[ambient]``:
  ``E(n) = E_up(λ) · ((1 + n·up)/2 + floor_ratio · (1 − n·up)/2)``,
  ``L = E · m / π``;
- XYZ, paper eq. 5: ``K_m Σ x̄ (L_proj + L_amb) Δλ`` (the ambient term is the
  paper's ``XYZ_amb``).

Several projectors on one point: sum their :func:`radiance_on_surface`.
"""

from __future__ import annotations

import itertools

import numpy as np

from colorstation.colorimetry import DEFAULT_OBSERVER, spectral_to_XYZ
from colorstation.errors import ColorstationError
from colorstation.simulate.projector import N_BANDS, ProjectorModel


def _per_point(value, n: int, key: str, width: int | None = None) -> np.ndarray:
    """Broadcast a scalar/(n,) (``width=None``) or (width,)/(n, width) array to n points."""
    a = np.asarray(value, dtype=np.float64)
    shape = (n,) if width is None else (n, width)
    try:
        return np.broadcast_to(a, shape)
    except ValueError:
        raise ColorstationError(
            f"{key} has shape {a.shape}", key=key, expected=f"an array broadcastable to {shape}"
        ) from None


def radiance_on_surface(model: ProjectorModel, rgb, distance, cos_incidence, reflectance) -> np.ndarray:
    """Spectral radiance of Lambertian points lit by one projector (paper eq. 4).

    Parameters
    ----------
    model : ProjectorModel
    rgb : (n, 3) float, drive values 0…1
    distance : (n,) or scalar float, m, lens centre to the point (``d_q``)
    cos_incidence : (n,) or scalar float, ``−r_qᵀ n_q``; values < 0 (the
        light reaches the back side) give no light
    reflectance : (n, n_λ) or (n_λ,) float, diffuse reflectance 0…1

    Returns
    -------
    (n, n_λ) float64, W sr⁻¹ m⁻² nm⁻¹
    """
    L_c = model.lens_radiance(rgb)
    n = len(L_c)
    d = _per_point(distance, n, "distance")
    if np.any(~(d > 0)):
        raise ColorstationError("distance must be positive", key="distance", expected="d > 0 in metres")
    c = np.clip(_per_point(cos_incidence, n, "cos_incidence"), 0.0, 1.0)
    m = _per_point(reflectance, n, "reflectance", N_BANDS)
    return L_c * (c / (np.pi * d**2))[:, None] * m  # eq. 4


def ambient_irradiance(E_up, up, floor_ratio: float, normal) -> np.ndarray:
    """Room-light irradiance on surfaces of unit normal ``normal`` (formats.md).

    Parameters
    ----------
    E_up : (n_λ,) float, W m⁻² nm⁻¹ on a surface facing ``up``
    up : (3,) float, direction (normalised here)
    floor_ratio : float, irradiance facing down relative to facing up
    normal : (n, 3) float, surface normals (normalised here)

    Returns
    -------
    (n, n_λ) float64, W m⁻² nm⁻¹
    """
    normal = np.atleast_2d(np.asarray(normal, dtype=np.float64))
    up = np.asarray(up, dtype=np.float64)
    if normal.shape[1:] != (3,) or up.shape != (3,):
        raise ColorstationError(
            f"normal {normal.shape} / up {up.shape}", key="normal", expected="normals (n, 3) and up (3,)"
        )
    cos_up = normal @ (up / np.linalg.norm(up)) / np.linalg.norm(normal, axis=1)
    weight = (1 + cos_up) / 2 + floor_ratio * (1 - cos_up) / 2
    return weight[:, None] * _per_point(E_up, 1, "E_up", N_BANDS)


def ambient_radiance(E_up, up, floor_ratio: float, normal, reflectance) -> np.ndarray:
    """Radiance of Lambertian points under the room light: ``E(n) · m / π``, (n, n_λ).

    ``reflectance`` is (n, n_λ) or (n_λ,); other arguments as
    :func:`ambient_irradiance`.
    """
    E = ambient_irradiance(E_up, up, floor_ratio, normal)
    return E * _per_point(reflectance, len(E), "reflectance", N_BANDS) / np.pi


def observed_XYZ(
    model: ProjectorModel,
    rgb,
    distance,
    cos_incidence,
    reflectance,
    *,
    normal=None,
    E_up=None,
    up=(0.0, 0.0, 1.0),
    floor_ratio: float = 0.0,
    observer: str = DEFAULT_OBSERVER,
) -> np.ndarray:
    """Absolute XYZ (n, 3) in cd/m² seen on the object: projector plus room light (eq. 5).

    Projector arguments as :func:`radiance_on_surface`. The room light is
    added when ``E_up`` (n_λ,) is given; it then needs ``normal`` (n, 3).
    """
    L = radiance_on_surface(model, rgb, distance, cos_incidence, reflectance)
    if E_up is not None:
        if normal is None:
            raise ColorstationError(
                "room light needs the surface normals", key="normal", expected="normal (n, 3) with E_up"
            )
        L = L + ambient_radiance(E_up, up, floor_ratio, normal, reflectance)
    return spectral_to_XYZ(L, observer)


def instrument_noise(radiance, noise: float, rng: np.random.Generator, noise_floor: float = 0.0) -> np.ndarray:
    """Spectroradiometer noise on true radiances (n, n_λ).

    ``L · (1 + noise · ε₁) + noise_floor · ε₂`` with independent standard
    normal ε per reading and band: ``noise`` is the relative (shot and
    gain) noise, ``noise_floor`` the dark noise in W sr⁻¹ m⁻² nm⁻¹.
    """
    L = np.asarray(radiance, dtype=np.float64)
    if noise < 0 or noise_floor < 0:
        raise ColorstationError("negative noise level", key="noise", expected="noise ≥ 0")
    return L * (1 + noise * rng.standard_normal(L.shape)) + noise_floor * rng.standard_normal(L.shape)


def measure_lut_spectra(
    model: ProjectorModel,
    nodes,
    distance: float,
    cos_incidence: float,
    reflectance,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
    noise_floor: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Simulated spectroradiometer readings of a full LUT grid at the measurement pixel.

    Parameters
    ----------
    nodes : three (N_c,) arrays, drive values 0…1 of R, G, B
    distance, cos_incidence : float, geometry of the measured surface point
    reflectance : (n_λ,) float, of the measured surface (e.g. a white tile)
    noise, noise_floor : see :func:`instrument_noise`; need ``rng`` when > 0

    Returns
    -------
    rgb : (N_r·N_g·N_b, 3) float64, channel-major (R slowest, B fastest)
    radiance : (N_r·N_g·N_b, n_λ) float64, W sr⁻¹ m⁻² nm⁻¹
    """
    nodes = [np.asarray(v, dtype=np.float64) for v in nodes]
    if len(nodes) != 3 or any(v.ndim != 1 or v.size < 2 for v in nodes):
        raise ColorstationError(
            "nodes must be three 1-D arrays",
            key="nodes",
            expected="(N_r,), (N_g,), (N_b,) drive values, at least 2 each",
        )
    for v in nodes:
        if np.any(np.diff(v) <= 0) or v[0] < 0 or v[-1] > 1:
            raise ColorstationError(
                f"nodes {v.tolist()} not increasing in 0…1",
                key="nodes",
                expected="strictly increasing drive values in 0…1",
            )
    rgb = np.array(list(itertools.product(*nodes)), dtype=np.float64)
    radiance = radiance_on_surface(model, rgb, distance, cos_incidence, reflectance)
    if noise > 0 or noise_floor > 0:
        if rng is None:
            raise ColorstationError(
                "noise needs a random generator", key="rng", expected="rng=np.random.default_rng(seed)"
            )
        radiance = instrument_noise(radiance, noise, rng, noise_floor)
    return rgb, radiance
