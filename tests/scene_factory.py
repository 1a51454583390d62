"""Scenes built on the fly for tests: a plane or a bent panel, spectra, a simulated LUT.

The LUT is "measured" with the project's projector simulator
(colorstation.simulate), so a test can solve drive values with the engine and
then project them with the simulator to see the true colour on the object.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np

from colorstation.colorimetry import XYZ_to_Lab, spectral_to_XYZ
from colorstation.io.scene_toml import write_scene_toml
from colorstation.io.ti3 import write_lut
from colorstation.poses import Pose, look_at
from colorstation.simulate.physics import measure_lut_spectra, observed_XYZ
from colorstation.simulate.projector import ProjectorModel
from colorstation.spectra import WAVELENGTHS

INTRINSICS = {"fx": 1650.0, "fy": 1650.0, "cx": 699.5, "cy": 524.5}
RESOLUTION = (1400, 1050)


def smooth(centre, width, low, high):
    return low + (high - low) / (1 + np.exp(-(WAVELENGTHS - centre) / width))


SPECTRA = {
    "clay": smooth(560, 30, 0.22, 0.45),
    "primer": smooth(500, 60, 0.55, 0.62),
    "tile": np.full(WAVELENGTHS.size, 0.95),
    "room": 0.0002 * smooth(520, 50, 0.3, 1.0),
    "paint": smooth(600, 15, 0.05, 0.6),
}


def write_csv(path: Path, values: np.ndarray) -> None:
    lines = ["wavelength_nm,value"] + [f"{w:g},{v:.8g}" for w, v in zip(WAVELENGTHS, values)]
    path.write_text("\n".join(lines) + "\n")


def write_pose(path: Path, pose: Pose) -> None:
    path.write_text(json.dumps(pose.to_dict()))


def plane_obj(path: Path, size=2.0, n=24, bend=0.0) -> None:
    """A square panel in z = bend·x² with two groups split at x = 0 and vertex normals."""
    xs = np.linspace(-size / 2, size / 2, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    Z = bend * X**2
    verts = np.stack([X, Y, Z], -1).reshape(-1, 3)
    normals = np.stack([-2 * bend * X, np.zeros_like(X), np.ones_like(X)], -1).reshape(-1, 3)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in verts]
    lines += [f"vn {x:.9g} {y:.9g} {z:.9g}" for x, y, z in normals]
    for group, rows in (("clay", range(n // 2)), ("primer", range(n // 2, n))):
        lines.append(f"g {group}")
        for i in rows:
            for j in range(n):
                a, b, c, d = (
                    i * (n + 1) + j + 1,
                    (i + 1) * (n + 1) + j + 1,
                    (i + 1) * (n + 1) + j + 2,
                    i * (n + 1) + j + 2,
                )
                lines.append(f"f {a}//{a} {b}//{b} {c}//{c}")
                lines.append(f"f {a}//{a} {c}//{c} {d}//{d}")
    path.write_text("\n".join(lines) + "\n")


def variants_data(variants: dict) -> dict:
    """``{variant: {material: desired}}`` with each desired colour a dict or a TOML fragment ("lab = [...]")."""
    return {
        v: {m: tomllib.loads(c) if isinstance(c, str) else c for m, c in cols.items()} for v, cols in variants.items()
    }


def default_pose(distance=1.6, offset=(0.0, 0.0)) -> Pose:
    return look_at((offset[0], offset[1] - 0.3, distance), (offset[0] * 0.5, 0.0, 0.0), up=(0, 1, 0))


def build_scene(
    directory: Path,
    *,
    model: ProjectorModel | None = None,
    grid: int | list = 12,
    noise: float = 0.0,
    measure_on_object: bool = False,
    bend: float = 0.0,
    variants: dict | None = None,
    seed: int = 1,
    ambient: bool = True,
) -> Path:
    """Write a complete scene into ``directory`` and return the scene TOML path."""
    directory.mkdir(parents=True, exist_ok=True)
    model = model or ProjectorModel.default()
    for name, values in SPECTRA.items():
        write_csv(directory / f"{name}.csv", values)
    plane_obj(directory / "panel.obj", bend=bend)
    pose = default_pose()
    write_pose(directory / "pose.json", pose)
    nodes = [np.linspace(0, 1, grid)] * 3 if isinstance(grid, int) else [np.asarray(grid)] * 3
    rng = np.random.default_rng(seed)
    if measure_on_object:
        measure_pose = look_at((0.3, -0.2, 1.5), (-0.4, 0.1, 0.0), up=(0, 1, 0))
        write_pose(directory / "measure_pose.json", measure_pose)
        # Pixel p hits the clay half at a known point; the engine casts it again.
        from colorstation.geometry.camera import Intrinsics, project_points

        intr = Intrinsics(*RESOLUTION, **INTRINSICS)
        point = np.array([[-0.4, 0.1, bend * 0.16]])
        uv, _ = project_points(intr, measure_pose, point)
        pixel = uv[0]
        d = float(np.linalg.norm(point[0] - measure_pose.position))
        normal = np.array([-2 * bend * point[0, 0], 0.0, 1.0])
        normal /= np.linalg.norm(normal)
        cos = float(-(point[0] - measure_pose.position) @ normal / d)
        reflectance = SPECTRA["clay"]
        surface = None
        measurement_pose = {"measurement_pose": "measure_pose.json"}
    else:
        pixel = np.array([700.0, 525.0])
        d, cos, reflectance = 1.5, 1.0, SPECTRA["tile"]
        surface = {"measurement_surface": {"distance": 1.5, "cos_incidence": 1.0, "reflectance": "tile.csv"}}
        measurement_pose = None
    rgb, radiance = measure_lut_spectra(
        model, nodes, d, cos, reflectance, noise=noise, rng=rng, noise_floor=noise * 1e-5
    )
    order = rng.permutation(len(rgb))
    write_lut(
        directory / "projector.ti3",
        rgb[order],
        radiance[order],
        spectral_to_XYZ(radiance[order]),
        {"MEASUREMENT_PIXEL": f"{pixel[0]:.6f} {pixel[1]:.6f}", "INSTRUMENT": "simulated"},
    )
    variants = variants or {
        "sand": {"clay": "lab = [55.0, 6.0, 18.0]", "primer": "lab = [60.0, -4.0, 8.0]"},
        "paint": {"clay": 'reflectance = "paint.csv"', "primer": "xyz = [12.0, 12.5, 11.0]"},
        "vivid": {"clay": "lab = [62.0, 62.0, 55.0]", "primer": "lab = [50.0, -55.0, 10.0]"},
    }
    main = {
        "resolution": list(RESOLUTION),
        "intrinsics": INTRINSICS,
        "measurement": "projector.ti3",
        **(measurement_pose or {}),
        **(surface or {}),
        "pose": "pose.json",
    }
    return write_panel_scene(directory, "test panel", {"main": main}, variants, ambient)


def write_panel_scene(
    directory: Path,
    name: str,
    projectors: dict,
    variants: dict,
    ambient: bool = True,
    *,
    mesh: str = "panel.obj",
    up=(0, 1, 0),
    **tables,
) -> Path:
    """Write directory/scene.toml: the mesh (groups clay and primer), room light from ``up`` if
    ``ambient``, a D50 100 lx design, the given projector and variant tables and any other ``tables``."""
    scene = {
        "name": name,
        "units": "m",
        "mesh": {"path": mesh},
        "materials": {
            "clay": {"reflectance": "clay.csv", "faces": "group:clay"},
            "primer": {"reflectance": "primer.csv", "faces": "group:primer"},
        },
        **({"ambient": {"irradiance": "room.csv", "up": list(up), "floor_ratio": 0.3}} if ambient else {}),
        "design": {"illuminant": "D50", "illuminance": 100.0},
        "projectors": projectors,
        "variants": variants_data(variants),
        **tables,
    }
    return write_scene_toml(directory / "scene.toml", scene)


def truth_Lab(station, model, frame, geometry, sel):
    """Lab on the object of the solved drive values at pixels ``sel`` (indices into geometry)."""
    scene = station.scene
    idx = geometry.index[sel]
    rgb = frame.rgb.reshape(-1, 3)[idx].astype(np.float64)
    return plane_Lab(scene, model, rgb, geometry.point[sel], geometry.pose.position, geometry.material[sel])


def plane_Lab(scene, model, rgb, point, eye, material) -> np.ndarray:
    """Lab (n, 3) on the plane z = 0 (normal +z) of drive values rgb (n, 3) sent by ``model`` from the lens at
    ``eye`` (3,) m to points (n, 3) m of material indices (n,), in the scene's room light."""
    to_lens = eye - point
    d = np.linalg.norm(to_lens, axis=1)
    refl = np.stack([scene.materials[scene.material_names[k]].reflectance for k in material])
    XYZ = observed_XYZ(
        model,
        rgb,
        d,
        to_lens[:, 2] / d,
        refl,
        normal=np.tile([0.0, 0.0, 1.0], (len(rgb), 1)),
        E_up=scene.ambient.irradiance,
        up=scene.ambient.up,
        floor_ratio=scene.ambient.floor_ratio,
    )
    return XYZ_to_Lab(XYZ, scene.white.XYZ_n)


def edit_file(path: Path, old: str, new: str) -> None:
    """Replace the first ``old`` in the text file at ``path`` with ``new``; ``old`` must be there."""
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))
