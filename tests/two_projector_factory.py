"""A two-projector test scene (one panel lit from both sides, a box on it casting shadows)
and the simulator's truth on it: the colour both projectors make together, and a brute-force
search for whether any pair of drive values makes a colour.

Projector ``a`` stands left of the panel, ``b`` right of it; their images
overlap in the middle. A box of the panel's own material (so only the depth
test, not the material, tells the box from the panel behind it) stands in
the overlap: from each projector it hides a strip of the panel that the
other one still lights. Each projector's LUT is "measured" with the
simulator (colorstation.simulate) on a white tile, so tests can solve with
the engine and check the sum of both projectors' light with the simulator.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from scene_factory import INTRINSICS, RESOLUTION, SPECTRA, plane_obj, write_csv, write_panel_scene, write_pose
from scipy.optimize import least_squares
from scipy.spatial import cKDTree

from colorstation.colorimetry import XYZ_to_Lab, spectral_to_XYZ
from colorstation.geometry.camera import project_points
from colorstation.io.ti3 import write_lut
from colorstation.poses import Pose, look_at
from colorstation.simulate.physics import ambient_radiance, measure_lut_spectra, radiance_on_surface
from colorstation.simulate.projector import ProjectorModel

POSES = {
    "a": look_at((-0.9, -0.3, 1.6), (-0.25, 0.0, 0.0), up=(0, 1, 0)),
    "b": look_at((0.9, -0.3, 1.6), (0.25, 0.0, 0.0), up=(0, 1, 0)),
}
BOX = ((0.2, 0.4), (-0.2, 0.2), (0.0, 0.25))
"""(x, y, z) extents of the box (m), on the primer half (x > 0) of the panel."""

PANEL_N = 24
"""Quads per side of the panel (scene_factory.plane_obj)."""

ROOM = SPECTRA["room"] / 10
"""Room light a tenth of scene_factory's: black then sits near L* 30 on the clay."""


def box_obj_lines(first_vertex: int, first_normal: int) -> list[str]:
    """OBJ lines of the box's five visible faces (no bottom), flat normals, group ``primer``."""
    (x0, x1), (y0, y1), (z0, z1) = BOX
    quads = [
        ((x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1), (0, 0, 1)),
        ((x0, y0, z0), (x0, y1, z0), (x0, y1, z1), (x0, y0, z1), (-1, 0, 0)),
        ((x1, y0, z0), (x1, y0, z1), (x1, y1, z1), (x1, y1, z0), (1, 0, 0)),
        ((x0, y0, z0), (x0, y0, z1), (x1, y0, z1), (x1, y0, z0), (0, -1, 0)),
        ((x0, y1, z0), (x1, y1, z0), (x1, y1, z1), (x0, y1, z1), (0, 1, 0)),
    ]
    lines = ["g primer"]
    for q, (*corners, normal) in enumerate(quads):
        lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in corners]
        lines.append(f"vn {normal[0]} {normal[1]} {normal[2]}")
        v, n = first_vertex + 4 * q, first_normal + q
        lines.append(f"f {v}//{n} {v + 1}//{n} {v + 2}//{n}")
        lines.append(f"f {v}//{n} {v + 2}//{n} {v + 3}//{n}")
    return lines


def write_mesh(path: Path, box: bool) -> None:
    plane_obj(path, n=PANEL_N)
    if box:
        first = (PANEL_N + 1) ** 2 + 1
        with open(path, "a") as fh:
            fh.write("\n".join(box_obj_lines(first, first)) + "\n")


def write_projector_lut(path: Path, model: ProjectorModel, grid: int) -> None:
    """Simulated LUT measured at pixel (700, 525) on a white tile 1.5 m away, normal incidence."""
    nodes = [np.linspace(0, 1, grid)] * 3
    rgb, radiance = measure_lut_spectra(model, nodes, 1.5, 1.0, SPECTRA["tile"])
    write_lut(
        path, rgb, radiance, spectral_to_XYZ(radiance), {"MEASUREMENT_PIXEL": "700 525", "INSTRUMENT": "simulated"}
    )


def build_two_projector_scene(
    directory: Path,
    variants: dict,
    *,
    models: dict | None = None,
    poses: dict[str, Pose] | None = None,
    grid: int = 12,
    box: bool = True,
    scale: float = 1.0,
) -> Path:
    """Write the scene into ``directory``; returns the scene TOML path.

    variants : {variant: {material: 'lab = [L, a, b]' …}} (materials clay, primer)
    models : {"a": ProjectorModel, "b": ProjectorModel}, default both the demo unit
    scale : resolution of both projectors relative to 1400 × 1050 (same lens)
    """
    directory.mkdir(parents=True, exist_ok=True)
    models = models or {"a": ProjectorModel.default(), "b": ProjectorModel.default()}
    poses = poses or POSES
    for name, values in SPECTRA.items():
        write_csv(directory / f"{name}.csv", ROOM if name == "room" else values)
    write_mesh(directory / "panel.obj", box)
    width, height = (int(round(r * scale)) for r in RESOLUTION)
    sx, sy = width / RESOLUTION[0], height / RESOLUTION[1]
    fx, fy = INTRINSICS["fx"] * sx, INTRINSICS["fy"] * sy
    cx, cy = (INTRINSICS["cx"] + 0.5) * sx - 0.5, (INTRINSICS["cy"] + 0.5) * sy - 0.5
    projectors = {}
    for name in ("a", "b"):
        write_pose(directory / f"pose_{name}.json", poses[name])
        write_projector_lut(directory / f"projector_{name}.ti3", models[name], grid)
        projectors[name] = {
            "resolution": [width, height],
            "intrinsics": {"fx": fx, "fy": fy, "cx": cx, "cy": cy},
            "measurement": f"projector_{name}.ti3",
            "measurement_surface": {"distance": 1.5, "cos_incidence": 1.0, "reflectance": "tile.csv"},
            "pose": f"pose_{name}.json",
        }
    return write_panel_scene(directory, "two projectors on a panel", projectors, variants)


def led_and_lamp() -> dict[str, ProjectorModel]:
    """Projector a: an RGB-LED unit (saturated primaries); b: the demo UHP-lamp unit."""
    return {"a": ProjectorModel.random(np.random.default_rng(2)), "b": ProjectorModel.default()}


def panel_points(geometry, rows: np.ndarray) -> np.ndarray:
    """The rows of a PixelGeometry whose hit lies on the panel (z = 0), not on the box."""
    return rows[np.abs(geometry.point[rows, 2]) < 1e-6]


def truth_XYZ(
    scene,
    models: dict,
    images: dict,
    points: np.ndarray,
    normals: np.ndarray,
    reflectance: np.ndarray,
    intrinsics: dict,
) -> np.ndarray:
    """XYZ (n, 3) the simulator shows at ``points`` (n, 3) on the panel.

    Each projector lights a point with its pixel nearest to the point's
    projection (its drive value from ``images[name]`` (h, w, 3), NaN as 0),
    as radiance_on_surface with the true distance and incidence; the room
    light is added once (docs/formats.md ambient model). ``reflectance``
    (n, n_λ); ``intrinsics`` {name: Intrinsics} at the images' resolution.
    """
    L = ambient_radiance(scene.ambient.irradiance, scene.ambient.up, scene.ambient.floor_ratio, normals, reflectance)
    for name, model in models.items():
        pose = scene.projectors[name].pose
        uv, _ = project_points(intrinsics[name], pose, points)
        h, w = images[name].shape[:2]
        u = np.clip(np.round(uv[:, 0]).astype(int), 0, w - 1)
        v = np.clip(np.round(uv[:, 1]).astype(int), 0, h - 1)
        rgb = np.nan_to_num(images[name][v, u].astype(np.float64))
        to_lens = pose.position - points
        d = np.linalg.norm(to_lens, axis=1)
        L = L + radiance_on_surface(model, rgb, d, np.einsum("ij,ij->i", to_lens, normals) / d, reflectance)
    return spectral_to_XYZ(L)


def truth_Lab(scene, *args) -> np.ndarray:
    """:func:`truth_XYZ` in CIELAB against the scene's reference white."""
    return XYZ_to_Lab(truth_XYZ(scene, *args), scene.white.XYZ_n)


def brute_force_split(
    models: dict, reflectance: np.ndarray, g: np.ndarray, target: np.ndarray, coarse: int = 7, starts: int = 4
) -> float:
    """Smallest |g_a X_a(I_a) + g_b X_b(I_b) − target|∞ (cd/m²) over drive pairs, on the simulator.

    X_i(I) is the XYZ of drive I on ``reflectance`` at unit form factor
    (lens_radiance · m, integrated); ``g`` (2,) the form factors cos/(π d²);
    ``target`` (3,) the colour minus the room light. A ``coarse``³ × ``coarse``³
    grid of pairs gives the ``starts`` best, each refined by bounded least
    squares on all six drive values (forward-difference Jacobian, h = 1e-7).
    """
    axis = np.linspace(0.0, 1.0, coarse)
    grid = np.array(list(itertools.product(axis, axis, axis)))
    names = list(models)

    def XYZ(i, rgb):
        return g[i] * spectral_to_XYZ(models[names[i]].lens_radiance(rgb) * reflectance)

    scale = np.abs(target).max()
    steps = np.vstack([np.zeros(3), 1e-7 * np.eye(3)])

    def residual(x):
        return (XYZ(0, x[None, :3])[0] + XYZ(1, x[None, 3:])[0] - target) / scale

    def jacobian(x):
        J = np.empty((3, 6))
        for i, part in enumerate((x[:3], x[3:])):
            h = np.where(part + 1e-7 > 1.0, -1.0, 1.0)[:, None] * steps[1:]
            values = XYZ(i, np.vstack([part, part + h]))
            J[:, 3 * i : 3 * i + 3] = ((values[1:] - values[0]) / np.diag(h)[:, None]).T / scale
        return J

    X_a, X_b = XYZ(0, grid), XYZ(1, grid)
    distance, nearest = cKDTree(X_b).query(target - X_a)
    best = np.inf
    for k in np.argsort(distance)[:starts]:
        fit = least_squares(
            residual,
            np.concatenate([grid[k], grid[nearest[k]]]),
            jac=jacobian,
            bounds=(0.0, 1.0),
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
            max_nfev=30,
        )
        best = min(best, np.abs(fit.fun).max() * scale)
        if best < 1e-6 * scale:
            break
    return best
