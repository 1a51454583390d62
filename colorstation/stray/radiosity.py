"""Spectral radiosity of the mock-up: the light its surfaces throw on each other.

With E_0(λ) the direct irradiance of a patch (projectors and room light),
m_p(λ) its reflectance and F the form factors (formats in formfactors.py),
the patches' radiosity after b bounces is (Siegl et al. eq. 2–3, spectral)

    B^(1) = m ⊙ E_0,   B^(j+1) = m ⊙ (E_0 + F_PP B^(j)),

and the indirect irradiance at a receiver is E_ind = F_RP B^(b). Its colour
on the receiver's material k is the ambient-like term
``XYZ_ind = K_m Σ cmf · m_k E_ind / π`` added to eq. 15's XYZ_amb.
Faces of no material reflect nothing here (their reflectance is unknown).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from colorstation.cache.store import cached
from colorstation.colorimetry import spectral_to_XYZ
from colorstation.spectra import WAVELENGTHS
from colorstation.stray.formfactors import form_factor_matrix, patch_visibility
from colorstation.stray.patches import Patches, build_patches, interpolate_receivers

# the modules whose source defines the cached patches, visibility and form factors
GEOMETRY_CODE = ("colorstation.stray.patches", "colorstation.stray.formfactors", "colorstation.stray.radiosity")


@dataclass(frozen=True)
class RadiosityGeometry:
    """What a mesh's interreflection needs that no drive image, material or pose changes.

    patches : Patches; F_RP : (R, P) float32 receiver → patch form factors with
    visibility; F_PP : (P, P) float32 patch → patch. Kept in the user cache
    (colorstation.cache, kind ``interreflection``), keyed by the mesh, the
    scene's projector positions (they pick each face's lit side), the ray
    caster and the source of :data:`GEOMETRY_CODE` (patch parameters included).
    """

    patches: Patches
    F_RP: np.ndarray
    F_PP: np.ndarray


def radiosity_geometry(scene, caster, timings: dict | None = None) -> RadiosityGeometry:
    """The :class:`RadiosityGeometry` of ``scene``'s mesh, from the cache when a run stored it.

    ``timings`` (dict, optional) receives the stages in ms: patches,
    visibility, form_factors when built; cache_load when read back.
    """
    mesh = scene.mesh
    eyes = np.array([spec.pose.position for spec in scene.projectors.values()], dtype=np.float64)
    built: dict = {}

    def build() -> RadiosityGeometry:
        t0 = time.perf_counter()
        pt = build_patches(mesh.vertices, mesh.faces, mesh.face_normals, eyes)
        radius = np.linalg.norm(pt.triangle - pt.centroid[:, None, :], axis=2).max(axis=1)
        t1 = time.perf_counter()
        visible = patch_visibility(caster, pt.centroid, pt.normal, pt.h)
        t2 = time.perf_counter()
        rows = np.arange(pt.n_patches, dtype=np.int64)
        args = (pt.triangle, pt.centroid, pt.normal, pt.area, radius, rows, visible)
        F_RP = form_factor_matrix(pt.receiver_point, pt.receiver_normal, pt.receiver_patch, *args)
        F_PP = form_factor_matrix(pt.centroid, pt.normal, rows, *args)
        built.update(patches=(t1 - t0) * 1e3, visibility=(t2 - t1) * 1e3, form_factors=(time.perf_counter() - t2) * 1e3)
        return RadiosityGeometry(pt, F_RP, F_PP)

    t0 = time.perf_counter()
    inputs = {
        "vertices": np.asarray(mesh.vertices, dtype=np.float64),
        "faces": np.asarray(mesh.faces, dtype=np.int64),
        "face_normals": np.asarray(mesh.face_normals, dtype=np.float64),
        "eyes": eyes,
        "caster": type(caster).__name__,
    }
    geometry = cached("interreflection", inputs, build, cls=RadiosityGeometry, code=GEOMETRY_CODE)
    if timings is not None:
        timings.update(built or {"cache_load": (time.perf_counter() - t0) * 1e3})
    return geometry


class Interreflection:
    """Patches, visibility and form factors of a scene's mesh (pose-independent, built once).

    Parameters
    ----------
    scene : Scene; caster : its ray caster (for visibility)
    """

    def __init__(self, scene, caster):
        self.scene = scene
        self.mesh = scene.mesh
        self.timings_ms: dict = {}
        geometry = radiosity_geometry(scene, caster, self.timings_ms)
        self.patches: Patches = geometry.patches
        self.F_RP, self.F_PP = geometry.F_RP, geometry.F_PP
        pt = self.patches
        reflectance = np.array([scene.materials[name].reflectance for name in scene.material_names] + [0 * WAVELENGTHS])
        self.patch_material = scene.face_material[pt.patch_face]
        self.patch_reflectance = reflectance[self.patch_material]  # (P, n_λ); −1 → the zero row
        self.receiver_material = scene.face_material[pt.receiver_face]
        self.receiver_reflectance = reflectance[self.receiver_material]
        w = scene.ambient.weight(pt.normal)
        self.ambient = w[:, None] * scene.ambient.irradiance[None, :]
        # F_RP's rows per receiving material, cut once
        self._material_rows = {
            k: (rows, np.ascontiguousarray(self.F_RP[rows]))
            for k in range(len(scene.material_names))
            if (rows := np.flatnonzero(self.receiver_material == k)).size
        }
        self._material_reflectance = reflectance[:-1]  # (K, n_λ)
        # XYZ of a radiosity on material k: K_m Δλ Σ cmf m_k B / π (eq. 5), (n_λ, K, 3)
        self._xyz_weights = spectral_to_XYZ(np.eye(len(WAVELENGTHS)), scene.observer)[:, None, :] * (
            self._material_reflectance.T[:, :, None] / np.pi
        )

    def last_radiosity(self, E_direct: np.ndarray, bounces: int) -> np.ndarray:
        """B^(bounces) (P, n_λ) float32 of the direct (P, n_λ) light plus the room's."""
        E0 = E_direct + self.ambient
        m = self.patch_reflectance
        B = (m * E0).astype(np.float32)
        for _ in range(bounces - 1):
            B = (m * (E0 + self.F_PP @ B)).astype(np.float32)
        return B

    def indirect_irradiance(self, E_direct: np.ndarray, bounces: int) -> np.ndarray:
        """E_ind (R, n_λ) W m⁻² nm⁻¹ at the receivers after ``bounces`` ≥ 1 of the direct (P, n_λ) light.

        The spectral reference of :meth:`receiver_XYZ`.
        """
        return (self.F_RP @ self.last_radiosity(E_direct, bounces)).astype(np.float64)

    def receiver_XYZ(self, E_direct: np.ndarray, bounces: int) -> np.ndarray:
        """XYZ (R, 3) cd/m² the indirect light gives on each receiver's own material.

        Everything after the last spectral bounce is linear, so it is done in
        XYZ: ``XYZ_k(B^(b))`` of each patch q for each receiving material k
        needs the last ``F_PP`` product only through the K·K·3 weighted sums
        ``Σ_λ m_j(λ) w_k(λ) B^(b−1)(λ)`` (j the material of q, w_k the CMFs
        times m_k/π), so that product has K²·3 columns, not n_λ. The same sums
        as :meth:`indirect_irradiance`, reassociated.
        """
        m = self.patch_reflectance
        B_own = m * (E_direct + self.ambient)  # m ⊙ E_0 (P, n_λ)
        weights = self._xyz_weights  # (n_λ, K, 3)
        own = (B_own @ weights.reshape(len(weights), -1)).reshape(len(B_own), -1, 3)
        if bounces > 1:
            B = self.last_radiosity(E_direct, bounces - 1)
            K = weights.shape[1]
            U = self._material_reflectance.T[:, None, :, None] * weights[:, :, None, :]  # (n_λ, K, J, 3)
            Y = (self.F_PP @ (B @ U.reshape(len(U), -1)).astype(np.float32)).reshape(-1, K, K, 3)
            valid = self.patch_material >= 0
            own[valid] += Y[np.flatnonzero(valid), :, self.patch_material[valid], :]
        out = np.zeros((self.patches.n_receivers, 3))
        for k, (rows, F) in self._material_rows.items():
            out[rows] = F @ own[:, k, :].astype(np.float32)
        return out

    def at_hits(self, face: np.ndarray, point: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Receiver values (R, c) interpolated at hits (face (n,), point (n, 3)) -> (n, c)."""
        pt = self.patches
        return interpolate_receivers(
            np.ascontiguousarray(face, dtype=np.int64),
            np.ascontiguousarray(point, dtype=np.float64),
            pt.frames,
            pt.level,
            pt.receiver_offset,
            np.ascontiguousarray(values, dtype=np.float64),
        )
