"""The scene as plain, immutable data (scene TOML, docs/formats.md): materials,
room light, projectors, desired colours.

The solvers take a :class:`Scene` and a pose and return results; the scene
is built by :func:`colorstation.scene.load.load_scene`, whole or not at all.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from colorstation.colorimetry import DesignWhite, Lab_to_XYZ, reflected_XYZ
from colorstation.errors import SceneError
from colorstation.geometry.camera import Intrinsics
from colorstation.geometry.mesh import Mesh
from colorstation.io.spectral_lut import SpectralLUT
from colorstation.io.uniformity import UniformityMeasurement
from colorstation.poses import Pose


@dataclass(frozen=True)
class MaterialSpec:
    """A diffuse material: ``reflectance`` (n_λ,) 0…1 on the working shape."""

    name: str
    reflectance: np.ndarray
    selector: str


@dataclass(frozen=True)
class AmbientSpec:
    """Room light: ``E(n) = E_up(λ)·((1 + n·up)/2 + floor_ratio·(1 − n·up)/2)``.

    ``irradiance`` is E_up (n_λ,) in W m⁻² nm⁻¹; ``up`` a unit vector (3,).
    """

    irradiance: np.ndarray
    up: np.ndarray
    floor_ratio: float

    def weight(self, normals: np.ndarray) -> np.ndarray:
        """The geometric factor of E(n) for unit normals (n, 3) -> (n,)."""
        return ambient_weight(normals, self.up, self.floor_ratio)


def ambient_weight(normals: np.ndarray, up: np.ndarray, floor_ratio: float) -> np.ndarray:
    """The contract's ambient model: E(n) / E_up = (1 + n·up)/2 + floor_ratio · (1 − n·up)/2, (n, 3) -> (n,)."""
    c = np.asarray(normals) @ np.asarray(up)
    return (1 + c) / 2 + floor_ratio * (1 - c) / 2


@dataclass(frozen=True)
class InterreflectionSpec:
    """``[interreflection]``: diffuse bounces between the mesh's own faces (0 = off)."""

    bounces: int = 0


# more bounces add less than the spread of a LUT measurement (each one is ≲ 0.3 of the last)
MAX_BOUNCES = 8


@dataclass(frozen=True)
class MeasurementSurface:
    """The surface the LUT was measured on, when it is not the mesh."""

    distance: float
    cos_incidence: float
    reflectance: np.ndarray


@dataclass(frozen=True)
class UniformitySpec:
    """The projector's uniformity measurement and the reflectance (n_λ,) of the surface it was measured on."""

    measurement: UniformityMeasurement
    reflectance: np.ndarray


@dataclass(frozen=True)
class TrackingSpec:
    """Tracking body of a projector and the eq. 1 target-to-projector transform.

    ``body`` is the 0-based id of the body in the tracker's 6d line;
    ``target_to_projector`` carries the tracked target's pose to the projector's.
    """

    body: int
    target_to_projector: Pose


@dataclass(frozen=True)
class ProjectorSpec:
    """A projector; ``lut`` is None only in scenes loaded with ``require_measurements=False``."""

    name: str
    intrinsics: Intrinsics
    lut: SpectralLUT | None
    pose: Pose
    measurement_pose: Pose | None
    measurement_surface: MeasurementSurface | None
    tracking: TrackingSpec | None
    uniformity: UniformitySpec | None = None
    lut_model: str = "auto"  # "auto" | "on" | "off": invert a model fitted to a sparse LUT (docs/lut_model.md)


@dataclass(frozen=True)
class DesiredColour:
    """A variant's colour for one material: ``kind`` is lab, xyz or reflectance.

    ``value`` is CIELAB (3,) against the reference white, absolute XYZ (3,)
    in cd/m² on the object, or a reflectance (n_λ,) on the working shape.
    """

    kind: str
    value: np.ndarray


@dataclass(frozen=True)
class Scene:
    """A loaded scene file: the mesh in ``units_scale`` metres per unit, its materials
    (``face_material`` (F,) int64 index into ``material_names``, −1 for none), the room
    light, the design white, the projectors and the variants (material → desired colour).

    ``warnings`` are the doubts loading found (faces of no material);
    ``fiducials`` the registration targets, name → (3,) position in scene units.
    """

    source: Path
    schema_version: int
    name: str
    units_scale: float
    observer: str
    mesh: Mesh
    materials: Mapping[str, MaterialSpec]
    material_names: tuple[str, ...]
    face_material: np.ndarray
    ambient: AmbientSpec
    white: DesignWhite
    projectors: Mapping[str, ProjectorSpec]
    variants: Mapping[str, Mapping[str, DesiredColour]]
    warnings: tuple[str, ...] = field(default=())
    fiducials: Mapping[str, np.ndarray] = field(default_factory=lambda: MappingProxyType({}))
    interreflection: InterreflectionSpec = field(default=InterreflectionSpec())

    def desired_XYZ(self, variant: str) -> dict[str, np.ndarray]:
        """Absolute XYZ (3,) in cd/m² wanted on each material of ``variant``.

        ``lab`` is taken against the reference white, ``xyz`` is absolute on
        the object, ``reflectance`` is the paint under the design illuminant,
        carried to the adapted white when ``[design] adaptation`` is given (CAT16).
        """
        if variant not in self.variants:
            raise SceneError(
                f"unknown variant {variant!r}",
                file=self.source,
                key="variants",
                expected=f"one of {sorted(self.variants)}",
            )
        out = {}
        for material, colour in self.variants[variant].items():
            if colour.kind == "lab":
                out[material] = Lab_to_XYZ(colour.value, self.white.XYZ_n)
            elif colour.kind == "xyz":
                out[material] = colour.value.copy()
            else:
                out[material] = self.white.adapted(reflected_XYZ(self.white.irradiance, colour.value, self.observer))
        return out
