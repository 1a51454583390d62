"""A scene lit by a projector whose output falls off across its image, with its uniformity file.

The LUT is measured at pixel p = (700, 525) of the falloff projector
(colorstation.simulate.falloff); the uniformity file is a 5 × 5 lattice and p
at full white, red, green and blue on a wall 2 m away. ``truth_Lab`` projects
solved drive values with the same falloff projector and analytic plane geometry.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scene_factory import RESOLUTION, SPECTRA, build_scene, plane_Lab, write_csv

from colorstation.geometry.camera import Intrinsics
from colorstation.io.uniformity import write_uniformity
from colorstation.measure.uniformity_plan import lattice_pixels, spots, wall_geometry
from colorstation.simulate.falloff import FalloffProjector, Vignetting, simulated_uniformity
from colorstation.simulate.projector import ProjectorModel

PIXEL_P = (700.0, 525.0)
WALL_DISTANCE = 2.0


def falloff_projector(corner=0.72, tilt=0.03) -> FalloffProjector:
    return FalloffProjector(ProjectorModel.default(), Vignetting(*RESOLUTION, corner=corner, tilt=tilt))


def write_uniformity_file(
    path: Path, projector: FalloffProjector, intrinsics: Intrinsics, lattice=(5, 5), noise=0.0, pixel=PIXEL_P
):
    """The simulated session's file: every lattice pixel and p at each drive, on the default wall."""
    plan = spots(lattice_pixels(intrinsics, lattice, pixel))
    pixels = np.array([s.pixel for s in plan])
    rgb = np.array([s.rgb for s in plan])
    d, cos = wall_geometry(intrinsics, pixels, WALL_DISTANCE)
    rng = np.random.default_rng(7)
    L = simulated_uniformity(projector, pixels, rgb, d, cos, SPECTRA["tile"], noise=noise, rng=rng)
    write_uniformity(path, pixels, d, cos, rgb, L)


def build_falloff_scene(directory: Path, projector: FalloffProjector, *, with_file=True, grid=12, noise=0.0) -> Path:
    """build_scene with the falloff projector; with ``with_file`` the scene names its uniformity file."""
    path = build_scene(directory, model=projector.at(PIXEL_P), grid=grid)
    if with_file:
        scene = path.read_text()
        from colorstation.scene import load_scene

        intr = load_scene(path).projectors["main"].intrinsics
        write_uniformity_file(directory / "uniformity.ti3", projector, intr, noise=noise)
        write_csv(directory / "wall.csv", SPECTRA["tile"])
        key = 'uniformity = { measurement = "uniformity.ti3", reflectance = "wall.csv" }\n'
        path.write_text(scene.replace('pose = "pose.json"\n', 'pose = "pose.json"\n' + key, 1))
    return path


def truth_Lab(scene, projector: FalloffProjector, rgb, pixels, point, eye, material) -> np.ndarray:
    """Lab (n, 3) on the plane z = 0 (normal +z) of drive values (n, 3) sent at pixels (n, 2)."""
    return plane_Lab(scene, projector.at(pixels), rgb, point, eye, material)
