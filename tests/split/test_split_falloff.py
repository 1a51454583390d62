"""Two projectors that fall off across their images split colours as well as uniform ones,
when the scene names their uniformity files; checked with the falloff simulator's physics."""

import numpy as np
import pytest
from falloff_factory import write_uniformity_file
from scene_factory import SPECTRA, write_csv
from two_projector_factory import build_two_projector_scene, panel_points

from colorstation.colorimetry import XYZ_to_Lab, delta_E, spectral_to_XYZ
from colorstation.geometry.camera import project_points
from colorstation.io.ti3 import write_lut
from colorstation.simulate.falloff import FalloffProjector, Vignetting
from colorstation.simulate.physics import ambient_radiance, measure_lut_spectra, radiance_on_surface
from colorstation.simulate.projector import ProjectorModel
from colorstation.solve.frame import MASK_OVERLAP, SolveOptions
from colorstation.split.overlap import solve_overlapping
from colorstation.station import Station

SCALE = 0.2
WIDTH, HEIGHT = 280, 210
PIXEL_P = (140.0, 105.0)
VARIANTS = {"vivid": {"clay": "lab = [55.0, 60.0, 30.0]", "primer": "lab = [60.0, -45.0, -10.0]"}}
NAMES = ("a", "b")


@pytest.fixture(scope="module")
def projectors():
    vignetting = Vignetting(WIDTH, HEIGHT, corner=0.72, tilt=0.03)
    return {
        "a": FalloffProjector(ProjectorModel.default(), vignetting),
        "b": FalloffProjector(ProjectorModel.default(1), vignetting),
    }


def build(directory, projectors, with_file):
    path = build_two_projector_scene(directory, VARIANTS, scale=SCALE)
    from colorstation.scene import load_scene

    scene = load_scene(path)
    text = path.read_text()
    write_csv(directory / "wall.csv", SPECTRA["tile"])
    for name, projector in projectors.items():
        nodes = [np.linspace(0, 1, 12)] * 3
        rgb, radiance = measure_lut_spectra(projector.at(PIXEL_P), nodes, 1.5, 1.0, SPECTRA["tile"])
        keywords = {"MEASUREMENT_PIXEL": f"{PIXEL_P[0]:g} {PIXEL_P[1]:g}", "INSTRUMENT": "simulated"}
        write_lut(directory / f"projector_{name}.ti3", rgb, radiance, spectral_to_XYZ(radiance), keywords)
        if with_file:
            write_uniformity_file(
                directory / f"u_{name}.ti3", projector, scene.projectors[name].intrinsics, pixel=PIXEL_P
            )
            key = f'pose = "pose_{name}.json"\n'
            text = text.replace(
                key, key + f'uniformity = {{ measurement = "u_{name}.ti3", reflectance = "wall.csv" }}\n'
            )
    path.write_text(text)
    return Station(path)


def overlap_dE(station, projectors, frames, name):
    """Simulated ΔE*ab at the panel points of ``name``'s reproduced overlap pixels, both projectors' falloff."""
    scene = station.scene
    geo, frame = station.geometry(name), frames[name]
    rows = panel_points(geo, np.flatnonzero(frame.mask.reshape(-1)[geo.index] == MASK_OVERLAP))
    points = geo.point[rows]
    refl = np.stack([scene.materials[scene.material_names[k]].reflectance for k in geo.material[rows]])
    normals = np.tile([0.0, 0.0, 1.0], (rows.size, 1))
    L = ambient_radiance(scene.ambient.irradiance, scene.ambient.up, scene.ambient.floor_ratio, normals, refl)
    for n, projector in projectors.items():
        spec = scene.projectors[n]
        uv, _ = project_points(spec.intrinsics, spec.pose, points)
        u = np.clip(np.round(uv[:, 0]).astype(int), 0, WIDTH - 1)
        v = np.clip(np.round(uv[:, 1]).astype(int), 0, HEIGHT - 1)
        rgb = np.nan_to_num(frames[n].rgb[v, u].astype(np.float64))
        to_lens = spec.pose.position - points
        d = np.linalg.norm(to_lens, axis=1)
        model = projector.at(np.stack([u, v], axis=1).astype(np.float64))
        L = L + radiance_on_surface(model, rgb, d, np.einsum("ij,ij->i", to_lens, normals) / d, refl)
    Lab = XYZ_to_Lab(spectral_to_XYZ(L), scene.white.XYZ_n)
    return delta_E(Lab, frame.desired_Lab.reshape(-1, 3)[geo.index[rows]])


def test_split_with_the_files_reproduces_the_overlap(tmp_path_factory, projectors):
    results = {}
    for with_file in (True, False):
        station = build(tmp_path_factory.mktemp(f"split{int(with_file)}"), projectors, with_file)
        frames = solve_overlapping(station, NAMES, "vivid", SolveOptions(out_of_gamut="nearest"))
        results[with_file] = {n: overlap_dE(station, projectors, frames, n) for n in NAMES}
        for n in NAMES:
            assert results[with_file][n].size > 0.5 * frames[n].stats()["overlap"]["pixels"]
    for n in NAMES:
        de, without = results[True][n], results[False][n]
        assert de.mean() <= 0.4 and np.percentile(de, 99) <= 1.0, (n, de.mean(), np.percentile(de, 99))
        assert np.percentile(without, 99) > 2 * np.percentile(de, 99)
