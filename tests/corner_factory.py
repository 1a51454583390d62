"""An inner corner for interreflection tests: a clay panel and a primer sill 100° apart.

The panel lies in z = 0 (x in ±W/2, y in 0…PANEL), the sill leaves the crease
(y = z = 0) at 100° to it. The faces are separate grids (the crease's
vertices are not shared). ``truth_Lab`` lights the corner with the project's
projector simulator and its independent interreflection model.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scene_factory import INTRINSICS, RESOLUTION, SPECTRA, write_csv, write_panel_scene, write_pose

from colorstation.colorimetry import XYZ_to_Lab, spectral_to_XYZ
from colorstation.io.ti3 import write_lut
from colorstation.poses import look_at
from colorstation.simulate.interreflection import interreflected_irradiance, projected_irradiance, surface_elements
from colorstation.simulate.physics import ambient_irradiance, measure_lut_spectra
from colorstation.simulate.projector import ProjectorModel
from colorstation.solve.pixels import scaled_intrinsics

WIDTH, PANEL, SILL = 0.6, 0.6, 0.3
ANGLE = np.radians(100.0)
SILL_DIR = np.array([0.0, np.cos(ANGLE), np.sin(ANGLE)])
PANEL_NORMAL = np.array([0.0, 0.0, 1.0])
SILL_NORMAL = np.array([0.0, np.sin(ANGLE), -np.cos(ANGLE)])  # into the corner
BISECTOR = (np.array([0.0, 1.0, 0.0]) + SILL_DIR) / np.linalg.norm(np.array([0.0, 1.0, 0.0]) + SILL_DIR)
POSES = [
    look_at(1.3 * BISECTOR + [0.0, 0.05, 0.0], [0.0, 0.12, 0.08], up=(1, 0, 0)),
    look_at(1.1 * BISECTOR + [0.25, 0.1, 0.05], [0.05, 0.15, 0.05], up=(1, 0, 0)),
    look_at(1.5 * BISECTOR + [-0.2, -0.05, 0.1], [-0.05, 0.1, 0.1], up=(1, 0, 0)),
]
TRUTH_ELEMENT = 0.025  # element size of the truth's radiosity (m)


def corner_obj(path: Path, n: int = 12) -> None:
    """Two grids, ``g clay`` (the panel) and ``g primer`` (the sill), wound toward the corner."""
    lines, faces, offset = [], [], 1
    for group, direction, length, m in (
        ("clay", np.array([0.0, 1.0, 0.0]), PANEL, n),
        ("primer", SILL_DIR, SILL, n // 2),
    ):
        xs = np.linspace(-WIDTH / 2, WIDTH / 2, n + 1)
        ss = np.linspace(0.0, length, m + 1)
        for x in xs:
            for s in ss:
                p = np.array([x, 0.0, 0.0]) + s * direction
                lines.append(f"v {p[0]:.9g} {p[1]:.9g} {p[2]:.9g}")
        faces.append(f"g {group}")
        for i in range(n):
            for j in range(m):
                a, b = offset + i * (m + 1) + j, offset + (i + 1) * (m + 1) + j
                faces.append(f"f {a} {b} {b + 1}")
                faces.append(f"f {a} {b + 1} {a + 1}")
        offset += (n + 1) * (m + 1)
    path.write_text("\n".join(lines + faces) + "\n")


def build_corner(
    directory: Path, *, bounces: int = 2, model: ProjectorModel | None = None, extra_projector=False
) -> Path:
    """Write the corner scene into ``directory``; returns the scene TOML path."""
    directory.mkdir(parents=True, exist_ok=True)
    model = model or ProjectorModel.default()
    for name, values in SPECTRA.items():
        write_csv(directory / f"{name}.csv", values)
    corner_obj(directory / "corner.obj")
    for i, pose in enumerate(POSES):
        write_pose(directory / f"pose{i}.json", pose)
    nodes = [np.linspace(0, 1, 12)] * 3
    rgb, radiance = measure_lut_spectra(model, nodes, 1.5, 1.0, SPECTRA["tile"])
    write_lut(
        directory / "projector.ti3",
        rgb,
        radiance,
        spectral_to_XYZ(radiance),
        {"MEASUREMENT_PIXEL": "700.000000 525.000000", "INSTRUMENT": "simulated"},
    )
    projectors = {"main": _projector("pose0.json")}
    if extra_projector:
        projectors["spare"] = _projector("pose2.json")
    variants = {"sand": {"clay": "lab = [58.0, 6.0, 18.0]", "primer": "lab = [66.0, -3.0, 8.0]"}}
    return write_panel_scene(
        directory,
        "inner corner",
        projectors,
        variants,
        mesh="corner.obj",
        up=(0, 0, 1),
        interreflection={"bounces": bounces},
    )


def _projector(pose: str) -> dict:
    """A projector table of the corner scene: the test LUT, measured on the tile, at ``pose``."""
    return {
        "resolution": list(RESOLUTION),
        "intrinsics": INTRINSICS,
        "measurement": "projector.ti3",
        "measurement_surface": {"distance": 1.5, "cos_incidence": 1.0, "reflectance": "tile.csv"},
        "pose": pose,
    }


def _lit_normals(scene) -> np.ndarray:
    clay = scene.material_names.index("clay")
    return np.where((scene.face_material == clay)[:, None], PANEL_NORMAL, SILL_NORMAL)


def truth_Lab(scene, model, images, geometry, rows, bounces=6):
    """Lab (m, 3) on the corner at hits ``rows`` of ``geometry`` with every projector showing its image.

    ``bounces`` of interreflection in the truth (0: none, the paper's physics).

    images : {name: (pose, scale, rgb (h, w, 3))}; a scene projector not in it shows black at its pose.
    """
    mesh = scene.mesh
    normals_face = _lit_normals(scene)
    elements = surface_elements(mesh.vertices[mesh.faces], normals_face, TRUTH_ELEMENT)
    refl = np.stack([scene.materials[m].reflectance for m in scene.material_names])
    elem_refl = refl[scene.face_material[elements[3]]]
    shown = {}
    for name, spec in scene.projectors.items():
        if name in images:
            shown[name] = images[name]
        else:
            intr = scaled_intrinsics(spec.intrinsics, 0.1)
            shown[name] = (spec.pose, 0.1, np.zeros((intr.height, intr.width, 3)))
    point = geometry.point[rows]
    normal = normals_face[geometry.face[rows]]
    E_elem = np.zeros((len(elements[0]), refl.shape[1]))
    E_point = np.zeros((len(point), refl.shape[1]))
    for name, (pose, scale, rgb) in shown.items():
        intr = scaled_intrinsics(scene.projectors[name].intrinsics, scale)
        E_elem += projected_irradiance(model, intr, pose, rgb, elements[0], elements[1])
        E_point += projected_irradiance(model, intr, pose, rgb, point, normal)
    amb = scene.ambient
    E_ind = 0.0
    if bounces:
        E_ind = interreflected_irradiance(
            elements,
            elem_refl,
            E_elem,
            point,
            normal,
            bounces,
            E_up=amb.irradiance,
            up=amb.up,
            floor_ratio=amb.floor_ratio,
        )
    E = E_point + ambient_irradiance(amb.irradiance, amb.up, amb.floor_ratio, normal) + E_ind
    L = E * refl[geometry.material[rows]] / np.pi
    return XYZ_to_Lab(spectral_to_XYZ(L, scene.observer), scene.white.XYZ_n)


def crease_distance(points: np.ndarray) -> np.ndarray:
    """Distance (n,) of points (n, 3) from the crease (the x axis)."""
    return np.hypot(points[:, 1], points[:, 2])
