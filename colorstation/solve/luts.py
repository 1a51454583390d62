"""Everything about one projector that does not change from frame to frame.

Built once per projector (and LUT): the measurement geometry (eq. 3), the
lens radiance, one transported XYZ LUT and its inversion structure per
material, the materials' ambient colours and the channel tone curves.
Per frame only the pose and the targets change.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from colorstation.colorimetry import spectral_to_XYZ
from colorstation.errors import ColorstationError, SceneError
from colorstation.geometry.camera import pixel_rays
from colorstation.invert import TetraLUT
from colorstation.lut.linearize import ToneCurves
from colorstation.lut.model.sparse import model_lut
from colorstation.lut.transport import MeasurementGeometry, ambient_XYZ, lens_radiance, material_lut, xyz_calibration
from colorstation.lut.uniformity import MaterialFalloff, SpectralFalloff, fit_falloff, material_falloff
from colorstation.scene.model import ProjectorSpec, Scene
from colorstation.solve.falloff_kernels import corrected_targets_kernel
from colorstation.solve.lightness import material_areas


@dataclass(frozen=True)
class MaterialLUT:
    """The transported LUT of one material.

    XYZ : (N_r, N_g, N_b, 3) LUT_k at unit form factor, cd/m² · (scene unit)²
    tetra : TetraLUT over the linear-light node coordinates
    ambient : (3,) XYZ in cd/m² of the material under E_up (multiply by E(n)'s weight)
    falloff : M_k(q) of the projector's uniformity measurement, None when output is uniform
    """

    name: str
    XYZ: np.ndarray
    tetra: TetraLUT
    ambient: np.ndarray
    falloff: MaterialFalloff | None = None


def _measurement_pixel(scene: Scene, spec: ProjectorSpec, problem: str) -> tuple[float, float]:
    """Pixel p (u, v) the LUT was measured at; a SceneError saying ``problem`` when the .ti3 file has none."""
    if spec.lut.measurement_pixel is None:
        raise SceneError(
            problem,
            file=scene.source,
            key=f"projectors.{spec.name}.measurement",
            expected='a MEASUREMENT_PIXEL "u v" keyword in the .ti3 file',
        )
    return spec.lut.measurement_pixel


def spectral_falloff(scene: Scene, spec: ProjectorSpec) -> SpectralFalloff:
    """r(q, λ) of the projector's uniformity measurement, relative to the LUT's pixel p."""
    key = f"projectors.{spec.name}.uniformity"
    try:
        return fit_falloff(
            spec.uniformity.measurement,
            spec.uniformity.reflectance,
            _measurement_pixel(scene, spec, "a uniformity measurement needs the pixel the LUT was measured at"),
            spec.intrinsics.width,
            spec.intrinsics.height,
        )
    except ColorstationError as exc:
        raise SceneError(str(exc), file=scene.source, key=f"{key}.measurement") from None


def measurement_geometry(scene: Scene, spec: ProjectorSpec, caster) -> MeasurementGeometry:
    """d_p, cos θ_p and m(p, λ) of eq. 3: the tile, or the mesh hit of pixel p."""
    if spec.measurement_surface is not None:
        s = spec.measurement_surface
        return MeasurementGeometry(s.distance, s.cos_incidence, s.reflectance)
    pixel = _measurement_pixel(scene, spec, "the LUT has no MEASUREMENT_PIXEL and no measurement_surface is given")
    origins, directions = pixel_rays(spec.intrinsics, spec.measurement_pose, np.asarray([pixel], dtype=np.float64))
    hits = caster.cast(origins, directions)
    face = int(hits.face[0])
    k = int(scene.face_material[face]) if face >= 0 else -1
    if k < 0:
        what, expected = (
            ("misses the mesh from the measurement pose", "a pose whose pixel p hits the object")
            if face < 0
            else ("hits a face of no material", "pixel p on a surface with a known reflectance")
        )
        raise SceneError(
            f"measurement pixel {pixel} {what}",
            file=scene.source,
            key=f"projectors.{spec.name}.measurement_pose",
            expected=expected,
        )
    material = scene.materials[scene.material_names[k]]
    return MeasurementGeometry(float(hits.distance[0]), float(hits.cos_incidence[0]), material.reflectance)


def full_resolution_pixels(spec: ProjectorSpec, width: int, height: int, index: np.ndarray) -> np.ndarray:
    """(u, v) (n, 2) in the projector's full image of flat indices (n,) into a width × height image."""
    index = np.asarray(index, dtype=np.int64)
    sx, sy = width / spec.intrinsics.width, height / spec.intrinsics.height
    return np.stack([(index % width + 0.5) / sx - 0.5, (index // width + 0.5) / sy - 0.5], axis=1)


class ProjectorLUTs:
    """Per-projector precomputation shared by all frames and variants.

    Parameters
    ----------
    scene : Scene
    name : projector name in ``scene.projectors``
    caster : ray caster of ``scene.mesh`` (needed when pixel p is cast into the mesh)
    linearize : invert in per-channel linear-light coordinates (see linearize.py)
    lut_model : "auto", "on" or "off" (colorstation.lut.model.sparse); None: the scene's ``lut_model``

    Attributes
    ----------
    lut : the LUT inverted: the measured one, or the dense LUT sampled from the model fitted to it
    lut_fit : FitReport of the model (``fitted`` False when the measured LUT is inverted)
    """

    def __init__(self, scene: Scene, name: str, caster, linearize: bool = True, lut_model: str | None = None):
        t0 = time.perf_counter()
        self.scene = scene
        self.spec = scene.projectors[name]
        modelled = model_lut(self.spec.lut, lut_model or self.spec.lut_model)
        self.lut = lut = modelled.lut
        self.lut_fit = modelled.report
        self.nodes = lut.nodes
        self.geometry = measurement_geometry(scene, self.spec, caster)
        self.calibration = xyz_calibration(lut, scene.observer)
        self.L_c = lens_radiance(lut, self.geometry)
        self.measured_XYZ = spectral_to_XYZ(lut.radiance, scene.observer) * self.calibration
        self.curves = ToneCurves.from_lut_Y(self.nodes, self.measured_XYZ[..., 1], linearize)
        self.falloff = None if self.spec.uniformity is None else spectral_falloff(scene, self.spec)
        self.materials: dict[str, MaterialLUT] = {}
        tetra_s = 0.0
        for material in scene.material_names:
            m = scene.materials[material]
            XYZ = material_lut(self.L_c, m.reflectance, scene.observer, self.calibration)
            t1 = time.perf_counter()
            tetra = TetraLUT.cached_build(self.curves.u_nodes, XYZ)
            tetra_s += time.perf_counter() - t1
            falloff = None
            if self.falloff is not None:
                falloff = material_falloff(self.falloff, self.L_c, m.reflectance, scene.observer, self.calibration)
            self.materials[material] = MaterialLUT(
                material, XYZ, tetra, ambient_XYZ(scene.ambient.irradiance, m.reflectance, scene.observer), falloff
            )
        total_s = time.perf_counter() - t0
        self.timings_ms = {"materials": 1e3 * (total_s - tetra_s), "tetra": 1e3 * tetra_s}
        """Set-up time: transport and per-material LUTs (eq. 3–5), and TetraLUT.build or its cached copy."""

    def under_room(self, scene: Scene) -> ProjectorLUTs:
        """These LUTs for ``scene``, the same scene under another room light (``[ambient]`` re-read):
        transport and inversion structures are shared, each material's ambient XYZ is recomputed."""
        other = copy.copy(self)
        other.scene = scene
        other.materials = {
            name: replace(
                m, ambient=ambient_XYZ(scene.ambient.irradiance, scene.materials[name].reflectance, scene.observer)
            )
            for name, m in self.materials.items()
        }
        return other

    @property
    def name(self) -> str:
        return self.spec.name

    def material(self, index: int) -> MaterialLUT:
        return self.materials[self.scene.material_names[index]]

    def falloff_matrices(self, k: int, width: int, height: int, index: np.ndarray) -> np.ndarray | None:
        """M_k(q) (n, 3, 3) at flat pixel indices (n,) of a width × height image, None if uniform.

        The image may be a preview of the projector's: pixel centres map back
        to its full resolution as in ``solve.pixels.scaled_intrinsics``.
        """
        falloff = self.material(k).falloff
        if falloff is None:
            return None
        return falloff.matrices(full_resolution_pixels(self.spec, width, height, index))

    def falloff_targets(self, k: int, width: int, height: int, index: np.ndarray, targets: np.ndarray):
        """(M_k(q)⁻¹ T (n, 3), luminance gain (n,)) at flat pixel indices (n,), or None if uniform.

        ``targets`` (n, 3) in LUT_k space without the falloff (eq. 15).
        """
        mat = self.material(k)
        if mat.falloff is None:
            return None
        f = mat.falloff.falloff
        uv = full_resolution_pixels(self.spec, width, height, index)
        return corrected_targets_kernel(
            np.ascontiguousarray(uv[:, 0]),
            np.ascontiguousarray(uv[:, 1]),
            f.x_scale,
            f.y_scale,
            f.powers,
            mat.falloff.A,
            np.asarray(mat.XYZ[-1, -1, -1], dtype=np.float64),
            np.ascontiguousarray(targets, dtype=np.float64),
        )

    @cached_property
    def measured_tetra(self) -> TetraLUT:
        """The LUT as measured at pixel p (for ``--method none``)."""
        return TetraLUT.cached_build(self.curves.u_nodes, self.measured_XYZ)

    @cached_property
    def material_areas(self) -> np.ndarray:
        """(n_materials,) surface area of each material, scene units² (the weights of eq. 6's mean)."""
        return material_areas(self.scene)

    @cached_property
    def gray_response(self):
        """f_p of eq. 11 from the measured gray ramp (the matrix baseline)."""
        from colorstation.lut.baselines import gray_response

        return gray_response(self.nodes, self.measured_XYZ[..., 1])

    def drive(self, u: np.ndarray) -> np.ndarray:
        """Drive values (n, 3) 0…1 of linear-light coordinates (n, 3) (the 1D step after eq. 9)."""
        return self.curves.to_drive(u)

    def linear(self, d: np.ndarray) -> np.ndarray:
        """Linear-light coordinates (n, 3) of drive values (n, 3)."""
        return self.curves.to_linear(d)
