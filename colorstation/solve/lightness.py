"""Eq. 6 as the paper means it: one mean L̄* per variant and scene.

The paper adjusts the desired image's lightness around its mean,
``L'* = (L* − L̄*) · S_g + L̄* + A_g``, with L̄* the mean over the desired
image as the observer sees it. That image is the object itself, so L̄* is
the mean of the desired L* over the object's surface: each material's L*
weighted by its area on the mesh. It depends on the variant and the scene
only — not on which projector solves, nor on its pose — so every projector
(and both of a split) aims at the same L'* for a material.
"""

from __future__ import annotations

import numpy as np

from colorstation.colorimetry import Lab_to_XYZ, XYZ_to_Lab, lightness_adjust


def material_areas(scene) -> np.ndarray:
    """Surface area (n_materials,) of each material's faces, in scene units²."""
    v = scene.mesh.vertices
    f = scene.mesh.faces
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    k = scene.face_material
    on = k >= 0
    return np.bincount(k[on], weights=area[on], minlength=len(scene.material_names))


def mean_lightness(scene, variant: str, areas: np.ndarray | None = None) -> float:
    """L̄* of eq. 6: the variant's desired L* averaged over the object's surface (area-weighted).

    ``areas`` (n_materials,) from :func:`material_areas` (computed when omitted).
    Materials the variant does not colour are not part of the desired image.
    """
    areas = material_areas(scene) if areas is None else areas
    wanted = scene.desired_XYZ(variant)
    weights = np.array([areas[scene.material_names.index(m)] for m in wanted])
    L = np.array([XYZ_to_Lab(xyz, scene.white.XYZ_n)[0] for xyz in wanted.values()])
    if weights.sum() <= 0:
        return float(L.mean()) if L.size else 0.0
    return float(np.sum(weights * L) / weights.sum())


def desired_per_material(scene, variant: str, options, areas: np.ndarray | None = None) -> dict[int, np.ndarray]:
    """Desired XYZ (3,) cd/m² per material index of ``variant``, after eq. 6.

    ``options`` carries S_g (``lightness_scale``) and A_g (``lightness_offset``);
    ``areas`` as for :func:`mean_lightness`.
    """
    if isinstance(options.lightness_offset, str):  # "auto" depends on the pixels: resolved by the solve
        raise ValueError('A_g "auto" must be resolved first (colorstation.solve.offset, Station.lightness_offset)')
    indices = {scene.material_names.index(m): xyz for m, xyz in scene.desired_XYZ(variant).items()}
    if options.lightness_scale == 1 and options.lightness_offset == 0:
        return indices
    XYZ_n = scene.white.XYZ_n
    mean = mean_lightness(scene, variant, areas)
    out = {}
    for k, xyz in indices.items():
        L, a, b = XYZ_to_Lab(xyz, XYZ_n)
        L_adj = float(lightness_adjust(L, options.lightness_scale, options.lightness_offset, mean))  # eq. 6
        out[k] = Lab_to_XYZ(np.array([L_adj, a, b]), XYZ_n)
    return out
