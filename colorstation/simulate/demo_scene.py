"""The bundled demo: a clay car-door panel, its room, paints and a simulated LUT.

``build_demo(root)`` writes, deterministically::

    root/measurements/{clay,primer,white_tile,room_warm_dim,paint_red}.csv
    root/measurements/demo/{scene.toml, two_projectors.toml, door.obj, pose.json, pose_rear.json,
                            measure_pose.json, target_to_projector.json}
    root/luts/{demo_projector.ti3, demo_projector_rear.ti3}

``scene.toml`` has one projector (``main``); ``two_projectors.toml`` adds
``rear``, an RGB-LED unit lighting the rear half of the door, where the two
overlap (colorstation.split.overlap).

``python -m colorstation.simulate.demo_scene [ROOT]`` regenerates them
(default: the repository root).

World frame: metres, z up, the door skin in the x–z plane facing −y (the
room side); x runs front (−0.5) to rear (+0.5) of the door.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from colorstation.colorimetry import spectral_to_XYZ
from colorstation.io.scene_toml import write_scene_toml
from colorstation.io.ti3 import write_lut
from colorstation.poses import Pose, look_at, save_pose
from colorstation.simulate.physics import measure_lut_spectra
from colorstation.simulate.projector import SIMULATED_PROJECTOR_KEY, model_from_spec, model_spec
from colorstation.spectra import WAVELENGTHS

SEED = 20261213  # instrument noise of the demo LUT
NOISE = 0.002  # 0.2 % per band and reading: a good spectroradiometer at these levels
LUT_NODES = np.array([0, 3, 7, 12, 19, 27, 36, 46, 57, 69, 84, 100]) / 100.0  # denser near black
MEASUREMENT_PIXEL = (700, 525)
TILE_DISTANCE = 1.5  # m, cos_incidence 1
ROOM_LUX = 15.0  # on an upward surface: a dim review room
FLOOR_RATIO = 0.25

# Door skin, in the (u, v) ∈ [0, 1]² parameters: x = -0.5 + u, z = Z0 + HEIGHT·v.
N_U, N_V = 170, 100  # quads: 34 000 triangles
Z0, HEIGHT = 0.25, 0.70
CREASE_V = 0.62  # character line
SILL_V = 0.14  # below it: the rolled-under sill strip, group "primer"
HANDLE = (0.28, 0.74, 0.09, 0.03, 0.018)  # recess centre x, z, half-axes x, z, depth (m)


def _sigmoid(centre: float, width: float) -> np.ndarray:
    return 1 / (1 + np.exp(-(WAVELENGTHS - centre) / width))


def demo_spectra() -> dict[str, np.ndarray]:
    """The demo's spectra on the working shape, by file stem.

    ``clay``, ``primer``, ``white_tile``, ``paint_red``: reflectance 0…1;
    ``room_warm_dim``: irradiance E_up in W m⁻² nm⁻¹ (``ROOM_LUX`` lux).
    """
    lam = WAVELENGTHS
    clay = 0.24 + 0.20 * _sigmoid(585, 38) - 0.03 * np.exp(-(((lam - 420) / 40) ** 2))  # brown modelling clay
    primer = 0.29 + 0.02 * _sigmoid(550, 60)  # grey primer
    tile = 0.955 - 0.035 * np.exp(-(lam - 380) / 25)  # white reference tile
    paint_red = 0.045 + 0.62 * _sigmoid(603, 13) + 0.015 * np.exp(-(((lam - 430) / 25) ** 2))  # solid red
    # warm-white LED (~3000 K): blue pump plus a broad phosphor band
    room = 0.10 * np.exp(-4 * np.log(2) * ((lam - 452) / 22) ** 2) + np.exp(
        -4 * np.log(2) * ((lam - 605) / 135) ** 2
    ) * _sigmoid(470, 12)
    room *= ROOM_LUX / spectral_to_XYZ(room)[1]
    return {"clay": clay, "primer": primer, "white_tile": tile, "room_warm_dim": room, "paint_red": paint_red}


def door_mesh() -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The door skin as a height field ``y = h(x, z)``.

    Gentle fore-aft curvature, tumblehome above a sharp character line, a
    handle recess, and a sill strip that rolls under (normals pointing down).

    Returns
    -------
    vertices : (V, 3) float64, m
    normals : (V, 3) float64, unit, facing −y (the room)
    faces : (F, 3) int64, counter-clockwise seen from −y
    groups : {"skin": (k,), "primer": (F−k,)} face indices
    """
    u = np.linspace(0.0, 1.0, N_U + 1)
    # rows denser at the character line so the crease is resolved (~2 mm)
    s = np.linspace(0.0, 1.0, 2001)
    density = 1 + 3 * np.exp(-(((s - CREASE_V) / 0.03) ** 2))
    cumulative = np.concatenate([[0], np.cumsum((density[1:] + density[:-1]) / 2)])
    v = np.interp(np.linspace(0, cumulative[-1], N_V + 1), cumulative, s)
    v[np.argmin(np.abs(v - SILL_V))] = SILL_V  # a row on the primer boundary
    X, Z = np.meshgrid(u - 0.5, Z0 + HEIGHT * v, indexing="ij")
    U, V = np.meshgrid(u, v, indexing="ij")
    above = np.maximum(V - CREASE_V, 0) / (1 - CREASE_V)
    Y = (
        0.035 * (2 * U - 1) ** 2  # fore-aft curvature
        + 0.11 * above**2
        + 0.02 * ((np.minimum(V, CREASE_V) - 0.4) / 0.4) ** 2  # tumblehome, lower bulge
        - 0.006 * np.exp(-(((V - CREASE_V) * HEIGHT / 0.006) ** 2))  # character line bead
        + 0.07 * (np.maximum(SILL_V - V, 0) / SILL_V) ** 2
    )  # rolled-under sill
    hx, hz, ax, az, depth = HANDLE
    r = np.hypot((X - hx) / ax, (Z - hz) / az)
    Y += depth * np.where(r < 1, np.cos(np.pi / 2 * r) ** 2, 0.0)
    dYdx = np.gradient(Y, u - 0.5, axis=0)
    dYdz = np.gradient(Y, Z0 + HEIGHT * v, axis=1)
    normals = np.stack([dYdx, -np.ones_like(Y), dYdz], axis=-1).reshape(-1, 3)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    vertices = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)

    i, j = np.meshgrid(np.arange(N_U), np.arange(N_V), indexing="ij")
    a = (i * (N_V + 1) + j).ravel()
    b, c, d = a + (N_V + 1), a + (N_V + 1) + 1, a + 1
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    sill = np.tile(v[j.ravel()] < SILL_V, 2)
    groups = {"skin": np.flatnonzero(~sill), "primer": np.flatnonzero(sill)}
    return vertices, normals, faces, groups


def write_obj(path: Path, vertices, normals, faces, groups) -> None:
    """Write a Wavefront OBJ with ``vn`` and one ``g`` block per group (1-based ``v//vn``)."""
    lines = ["# colorstation demo: clay door panel (metres, z up, skin facing -y)", "o door"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"vn {x:.5f} {y:.5f} {z:.5f}" for x, y, z in normals]
    for name, idx in groups.items():
        lines.append(f"g {name}")
        lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in faces[idx] + 1]
    path.write_text("\n".join(lines) + "\n")


def write_spectrum(path: Path, values: np.ndarray) -> None:
    """Write a ``wavelength_nm,value`` CSV on the working shape (header first, as formats.md)."""
    rows = ["wavelength_nm,value"]
    rows += [f"{w:.0f},{x:.6g}" for w, x in zip(WAVELENGTHS, values)]
    path.write_text("\n".join(rows) + "\n")


VARIANTS = {
    "sand": {"clay": {"lab": [64.0, 9.0, 26.0]}, "primer": {"lab": [32.0, 0.0, -1.0]}},
    "graphite": {"clay": {"xyz": [3.0, 3.1, 3.3]}, "primer": {"lab": [28.0, 0.0, -1.0]}},
    "red": {"clay": {"reflectance": "../paint_red.csv"}, "primer": {"lab": [30.0, 1.0, 0.0]}},
}
# The two choices of desired colours: the paint as it looks in a D50 booth at 150 lx (a
# swatch from the booth held beside the mock-up matches only once the eye has adapted), and
# the paper's: the paint under this room's own warm light (at 120 lx, see DESIGN_ROOM_COMMENTS).
DESIGN_D50 = {"illuminant": "D50", "illuminance": 150.0}
DESIGN_ROOM = {"illuminant": "room", "illuminance": 120.0}
DESIGN_ROOM_COMMENTS = {
    "design": 'desired colours as the paint looks under this room\'s light; adaptation = "D50" (optional)\n'
    "carries them with CAT16 to the white the reviewers are adapted to",
    "design.illuminant": "the [ambient] light's colour",
    "design.illuminance": "its colour at this level (omit: the room's own); brighter, the lamp runs out of warm\n"
    "light for sand, dimmer, the room's own light on the clay outweighs what the red paint reflects",
}
MAIN_PROJECTOR = ("main", "demo_projector.ti3", "pose.json", 1)
REAR_PROJECTOR = ("rear", "demo_projector_rear.ti3", "pose_rear.json", 2)
PROJECTOR_COMMENTS = {
    "projectors.main.tracking": "a DTrack body on the projector housing, 12 cm above and 5 cm behind the lens",
    "projectors.rear": "an RGB-LED projector closer in, on the rear half of the door: the two overlap there",
}


def demo_scene(name: str, projectors, design: dict) -> dict:
    """The demo's scene file as data (formats.md "Scene file"), for :func:`write_scene_toml`."""
    return {
        "schema_version": 1,
        "name": name,
        "units": "m",
        "observer": "CIE 1931 2 Degree Standard Observer",
        "mesh": {"path": "door.obj"},
        "materials": {
            "clay": {"reflectance": "../clay.csv", "faces": "group:skin"},
            "primer": {"reflectance": "../primer.csv", "faces": "group:primer"},
        },
        "ambient": {"irradiance": "../room_warm_dim.csv", "up": [0, 0, 1], "floor_ratio": FLOOR_RATIO},
        "design": design,
        "projectors": {
            projector: {
                "resolution": [1400, 1050],
                "intrinsics": {"fx": 1650.0, "fy": 1650.0, "cx": 699.5, "cy": 524.5},
                "distortion": [0.0, 0.0, 0.0, 0.0, 0.0],
                "measurement": f"../../luts/{lut}",
                "measurement_pose": "measure_pose.json",
                "measurement_surface": {
                    "distance": TILE_DISTANCE,
                    "cos_incidence": 1.0,
                    "reflectance": "../white_tile.csv",
                },
                "pose": pose,
                "tracking": {"body": body, "target_to_projector": "target_to_projector.json"},
            }
            for projector, lut, pose, body in projectors
        },
        "variants": VARIANTS,
    }


PROJECTOR_POSITION = (-0.25, -1.55, 0.85)
PROJECTOR_TARGET = (0.0, 0.0, 0.58)
REAR_POSITION = (0.75, -0.65, 0.75)
REAR_TARGET = (0.3, 0.0, 0.6)
REAR_MODEL_SEED = 2  # ProjectorModel.random with this seed: an RGB-LED unit with saturated primaries


def build_demo(root: str | Path) -> dict[str, Path]:
    """Write the demo under ``root`` (see module docstring); returns the files by name."""
    root = Path(root)
    demo = root / "measurements" / "demo"
    demo.mkdir(parents=True, exist_ok=True)
    (root / "luts").mkdir(parents=True, exist_ok=True)
    files = {}
    spectra = demo_spectra()
    for stem, values in spectra.items():
        files[stem] = root / "measurements" / f"{stem}.csv"
        write_spectrum(files[stem], values)

    files["door.obj"] = demo / "door.obj"
    write_obj(files["door.obj"], *door_mesh())
    files["pose.json"] = demo / "pose.json"
    save_pose(look_at(PROJECTOR_POSITION, PROJECTOR_TARGET), files["pose.json"])
    files["target_to_projector.json"] = demo / "target_to_projector.json"
    save_pose(Pose(np.eye(3), np.array([0.0, 0.12, 0.05])), files["target_to_projector.json"])
    files["measure_pose.json"] = demo / "measure_pose.json"
    save_pose(look_at((0.0, -TILE_DISTANCE, 0.6), (0.0, 0.0, 0.6)), files["measure_pose.json"])
    files["pose_rear.json"] = demo / "pose_rear.json"
    save_pose(look_at(REAR_POSITION, REAR_TARGET), files["pose_rear.json"])
    for stem, name, projectors, design, comments in (
        ("scene", "Door panel, clay (demo)", [MAIN_PROJECTOR], DESIGN_D50, {}),
        (
            "two_projectors",
            "Door panel, clay, two projectors (demo)",
            [MAIN_PROJECTOR, REAR_PROJECTOR],
            DESIGN_D50,
            {},
        ),
        (
            "room_light",
            "Door panel, clay, paint under the room's light (demo)",
            [MAIN_PROJECTOR],
            DESIGN_ROOM,
            DESIGN_ROOM_COMMENTS,
        ),
    ):
        files[f"{stem}.toml"] = write_scene_toml(
            demo / f"{stem}.toml", demo_scene(name, projectors, design), {**PROJECTOR_COMMENTS, **comments}
        )
    for stem, spec, seed, what in (
        ("demo_projector", model_spec("default"), SEED, "simulated UHP DLP"),
        ("demo_projector_rear", model_spec("random", REAR_MODEL_SEED), SEED + 1, "simulated RGB-LED DLP"),
    ):
        rgb, radiance = measure_lut_spectra(
            model_from_spec(spec),
            [LUT_NODES] * 3,
            TILE_DISTANCE,
            1.0,
            spectra["white_tile"],
            noise=NOISE,
            rng=np.random.default_rng(seed),
        )
        files[f"{stem}.ti3"] = root / "luts" / f"{stem}.ti3"
        write_lut(
            files[f"{stem}.ti3"],
            rgb,
            radiance,
            spectral_to_XYZ(radiance),
            {
                "DESCRIPTOR": f"colorstation demo LUT: {what} on a white tile at 1.5 m",
                "CREATED": "2026-12-13T10:00:00",
                "INSTRUMENT": "simulated",
                SIMULATED_PROJECTOR_KEY: spec,
                "MEASUREMENT_PIXEL": f"{MEASUREMENT_PIXEL[0]} {MEASUREMENT_PIXEL[1]}",
            },
        )
    return files


if __name__ == "__main__":
    build_demo(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parents[2])
