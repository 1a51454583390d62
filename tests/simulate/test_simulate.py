"""The projector simulator, the truth physics and the demo builder."""

from __future__ import annotations

import dataclasses
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from colorstation.colorimetry import spectral_to_XYZ
from colorstation.errors import ColorstationError
from colorstation.io.spectrum_files import read_spectrum_csv
from colorstation.simulate.physics import (
    ambient_irradiance,
    ambient_radiance,
    instrument_noise,
    measure_lut_spectra,
    observed_XYZ,
    radiance_on_surface,
)
from colorstation.simulate.projector import ProjectorModel, reference_luminance
from colorstation.spectra import WAVELENGTHS

N_L = WAVELENGTHS.size
REPO = Path(__file__).resolve().parents[2]


def models():
    rng = np.random.default_rng(7)
    return [ProjectorModel.default(), ProjectorModel.default(seed=3)] + [ProjectorModel.random(rng) for _ in range(8)]


def Y_of(model, rgb):
    return spectral_to_XYZ(model.lens_radiance(np.asarray(rgb, dtype=float)))[:, 1]


@pytest.mark.parametrize("model", models(), ids=lambda m: m.name)
def test_more_drive_more_light_per_channel(model):
    ramp = np.linspace(0, 1, 41)
    for ch in range(3):
        for base in (0.0, 0.6):
            rgb = np.full((41, 3), base)
            rgb[:, ch] = ramp
            L = model.lens_radiance(rgb)
            assert np.all(np.diff(spectral_to_XYZ(L)[:, 1]) > 0)
            if not np.any(model.shift_nm):  # a shifting primary moves light between bands
                assert np.all(np.diff(L, axis=0) >= -1e-15)


@pytest.mark.parametrize("model", models(), ids=lambda m: m.name)
def test_black_level_and_brightness_are_realistic(model):
    Y_black, Y_white = Y_of(model, [[0, 0, 0], [1, 1, 1]])
    assert Y_black > 0
    assert 500 < Y_white / Y_black < 4000
    assert 30 <= reference_luminance(Y_white) <= 80  # white at 1.5 m on a 0.4 reflector
    assert np.all(model.lens_radiance(np.zeros((1, 3))) > 0)


@pytest.mark.parametrize("model", models(), ids=lambda m: m.name)
def test_not_additive_and_not_chromaticity_constant(model):
    XYZ = spectral_to_XYZ(
        model.lens_radiance(
            np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [0.15, 0, 0], [0, 0.15, 0]], dtype=float)
        )
    )
    additive = XYZ[1] + XYZ[2] + XYZ[3] - 2 * XYZ[0]
    assert XYZ[4][1] / additive[1] > 1.05  # the white segment
    xy = XYZ[:, :2] / XYZ.sum(axis=1, keepdims=True)
    assert np.linalg.norm(xy[5] - xy[1]) > 0.01  # red desaturates towards black
    assert np.linalg.norm(xy[6] - xy[2]) > 0.01


def test_default_is_deterministic_and_seed_gives_unit_spread():
    a, b, c = ProjectorModel.default(), ProjectorModel.default(), ProjectorModel.default(seed=1)
    np.testing.assert_array_equal(a.primaries, b.primaries)
    assert not np.allclose(a.primaries, c.primaries)
    assert np.allclose(a.primaries, c.primaries, rtol=0.15)


def test_drive_input_is_clipped_and_validated():
    m = ProjectorModel.default()
    np.testing.assert_allclose(
        m.lens_radiance(np.array([[1.5, -0.2, np.nan]])), m.lens_radiance(np.array([[1.0, 0.0, 0.0]]))
    )
    with pytest.raises(ColorstationError, match="shape"):
        m.lens_radiance(np.zeros(3))
    np.testing.assert_allclose(m.tone(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])), [[0, 0, 0], [1, 1, 1]])


def test_led_primaries_shift_with_drive():
    rng = np.random.default_rng(0)
    m = next(m for m in iter(lambda: ProjectorModel.random(rng), None) if m.name == "led")
    assert np.any(m.shift_nm != 0)
    bare = dataclasses.replace(m, crosstalk=np.zeros((3, 3)), black=np.zeros(N_L))
    rgb = np.array([[0.5, 0, 0], [1, 0, 0]])
    L = bare.lens_radiance(rgb)
    centroid = (L @ WAVELENGTHS) / L.sum(axis=1)
    expected = m.shift_nm[0] * (1 - m.tone(rgb)[0, 0])
    assert centroid[1] - centroid[0] == pytest.approx(expected, abs=0.1)


def test_eq4_scaling_with_distance_incidence_and_reflectance():
    m = ProjectorModel.default()
    rgb = np.array([[0.8, 0.5, 0.3]] * 4)
    refl = np.linspace(0.2, 0.8, N_L)
    L = radiance_on_surface(m, rgb, [1.0, 2.0, 1.0, 1.0], [1.0, 1.0, 0.5, -0.3], refl)
    np.testing.assert_allclose(L[0] / L[1], 4.0)
    np.testing.assert_allclose(L[0] / L[2], 2.0)
    assert np.all(L[3] == 0)  # lit from behind
    np.testing.assert_allclose(L[0], m.lens_radiance(rgb[:1])[0] * refl / np.pi)
    with pytest.raises(ColorstationError, match="distance"):
        radiance_on_surface(m, rgb[:1], 0.0, 1.0, refl)
    with pytest.raises(ColorstationError, match="reflectance"):
        radiance_on_surface(m, rgb, 1.0, 1.0, np.ones(10))


def test_ambient_formula():
    E_up = np.linspace(0.001, 0.003, N_L)
    up = np.array([0.0, 0.0, 2.0])  # need not be unit
    normals = np.array([[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 0, 3.0]])
    E = ambient_irradiance(E_up, up, 0.25, normals)
    np.testing.assert_allclose(E[1] / E[0], 0.25)
    np.testing.assert_allclose(E[2], E_up * (1 + 0.25) / 2)
    np.testing.assert_allclose(E[3], E[0])
    refl = np.full(N_L, 0.4)
    np.testing.assert_allclose(ambient_radiance(E_up, up, 0.25, normals, refl), E * 0.4 / np.pi)


def test_observed_XYZ_adds_projector_and_room():
    m = ProjectorModel.default()
    rgb = np.array([[0.2, 0.4, 0.6], [1.0, 0.0, 0.5]])
    refl = np.full((2, N_L), 0.3)
    normal = np.array([[0, -1.0, 0], [0, -0.6, 0.8]])
    E_up = np.full(N_L, 0.002)
    XYZ = observed_XYZ(m, rgb, 1.7, [0.9, 0.6], refl, normal=normal, E_up=E_up, floor_ratio=0.2)
    expected = spectral_to_XYZ(
        radiance_on_surface(m, rgb, 1.7, [0.9, 0.6], refl) + ambient_radiance(E_up, (0, 0, 1), 0.2, normal, refl)
    )
    np.testing.assert_allclose(XYZ, expected)
    np.testing.assert_allclose(
        observed_XYZ(m, rgb, 1.7, [0.9, 0.6], refl), spectral_to_XYZ(radiance_on_surface(m, rgb, 1.7, [0.9, 0.6], refl))
    )
    with pytest.raises(ColorstationError, match="normal"):
        observed_XYZ(m, rgb, 1.7, 1.0, refl, E_up=E_up)


def test_measure_lut_spectra_covers_the_grid():
    m = ProjectorModel.default()
    nodes = [np.array([0, 0.3, 1.0]), np.array([0, 0.5, 0.8, 1.0]), np.array([0, 1.0])]
    tile = np.full(N_L, 0.95)
    rgb, L = measure_lut_spectra(m, nodes, 1.5, 1.0, tile)
    assert rgb.shape == (24, 3) and L.shape == (24, N_L)
    assert len({tuple(r) for r in rgb}) == 24
    for ch in range(3):
        np.testing.assert_array_equal(np.unique(rgb[:, ch]), nodes[ch])
    np.testing.assert_allclose(L, m.lens_radiance(rgb) * 0.95 / (np.pi * 1.5**2))
    with pytest.raises(ColorstationError, match="increasing"):
        measure_lut_spectra(m, [np.array([0, 0.5, 0.4])] * 3, 1.5, 1.0, tile)
    with pytest.raises(ColorstationError, match="rng"):
        measure_lut_spectra(m, nodes, 1.5, 1.0, tile, noise=0.01)


def test_instrument_noise_statistics():
    m = ProjectorModel.default()
    nodes = [np.linspace(0, 1, 6)] * 3
    tile = np.full(N_L, 0.95)
    _, exact = measure_lut_spectra(m, nodes, 1.5, 1.0, tile)
    _, noisy = measure_lut_spectra(m, nodes, 1.5, 1.0, tile, noise=0.01, rng=np.random.default_rng(1))
    rel = noisy / exact - 1
    assert abs(rel.mean()) < 1e-3
    assert rel.std() == pytest.approx(0.01, rel=0.05)
    dark = instrument_noise(np.zeros((2000, N_L)), 0.0, np.random.default_rng(2), noise_floor=1e-5)
    assert dark.std() == pytest.approx(1e-5, rel=0.05)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    from colorstation.simulate.demo_scene import build_demo

    root = tmp_path_factory.mktemp("demo")
    return root, build_demo(root)


def read_obj(path):
    groups, current, n_v, n_vn = {}, None, 0, 0
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            n_v += 1
        elif line.startswith("vn "):
            n_vn += 1
        elif line.startswith("g "):
            current = line[2:].strip()
            groups[current] = 0
        elif line.startswith("f "):
            groups[current] += 1
    return n_v, n_vn, groups


def test_demo_files_are_parseable(demo):
    root, files = demo
    n_v, n_vn, groups = read_obj(files["door.obj"])
    assert set(groups) == {"skin", "primer"} and n_v == n_vn
    assert 20_000 <= sum(groups.values()) <= 40_000 and groups["primer"] > 1000
    assert files["door.obj"].stat().st_size < 3e6
    scene = tomllib.loads(files["scene.toml"].read_text())
    assert set(scene["variants"]) == {"sand", "graphite", "red"}
    assert {"lab", "xyz", "reflectance"} == {k for v in scene["variants"].values() for k in v["clay"]}
    demo_dir = files["scene.toml"].parent
    projector = scene["projectors"]["main"]
    for rel in (
        scene["mesh"]["path"],
        projector["measurement"],
        projector["pose"],
        projector["measurement_pose"],
        projector["measurement_surface"]["reflectance"],
        scene["ambient"]["irradiance"],
        *(m["reflectance"] for m in scene["materials"].values()),
    ):
        assert (demo_dir / rel).is_file(), rel
    for stem in ("clay", "primer", "white_tile", "paint_red"):
        values = read_spectrum_csv(files[stem]).values
        assert values.shape == (N_L,) and 0 < values.min() and values.max() < 1
    room = read_spectrum_csv(files["room_warm_dim"]).values
    assert 10 <= spectral_to_XYZ(room)[1] <= 20  # lux on an upward surface


def test_demo_mesh_normals_match_faces():
    from colorstation.simulate.demo_scene import door_mesh

    vertices, normals, faces, groups = door_mesh()
    tri = vertices[faces]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    face_n /= np.linalg.norm(face_n, axis=1, keepdims=True)
    assert np.all(np.einsum("fk,fk->f", face_n, normals[faces].mean(axis=1)) > 0.9)  # steepest in the handle recess
    assert np.all(face_n[:, 1] < 0)  # facing the room
    assert normals[faces[groups["primer"]], 2].min() < -0.5  # the sill rolls under
    assert sorted(np.concatenate(list(groups.values()))) == list(range(len(faces)))


def test_demo_lut_reads_back(demo):
    from colorstation.io.ti3 import load_lut

    root, files = demo
    lut = load_lut(files["demo_projector.ti3"])
    assert [len(n) for n in lut.nodes] == [12, 12, 12]
    assert lut.measurement_pixel == (700, 525) and lut.keywords["INSTRUMENT"] == "simulated"
    tile = read_spectrum_csv(files["white_tile"]).values
    truth = ProjectorModel.default().lens_radiance(np.ones((1, 3)))[0] * tile / (np.pi * 1.5**2)
    np.testing.assert_allclose(lut.radiance[-1, -1, -1], truth, rtol=0.02)


def test_committed_demo_is_what_the_builder_writes(demo):
    from colorstation.io.ti3 import load_lut

    root, files = demo
    for _name, path in files.items():
        committed = REPO / path.relative_to(root)
        assert committed.is_file(), f"{committed} missing: run python -m colorstation.simulate.demo_scene"
        if path.suffix == ".ti3":  # the data, not write_lut's layout
            np.testing.assert_allclose(
                load_lut(committed).radiance,
                load_lut(path).radiance,
                rtol=1e-7,
                err_msg=f"{committed} is stale: regenerate the demo",
            )
        else:
            _assert_same_text_and_numbers(committed, path)


_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _assert_same_text_and_numbers(committed: Path, built: Path, rtol: float = 1e-9, atol: float = 1e-12):
    """The files say the same: equal text around the numbers and equal numbers within a tolerance (another CPU
    or libm changes a float's last digit, so bytes are not compared)."""
    a, b = committed.read_text(), built.read_text()
    assert _NUMBER.split(a) == _NUMBER.split(b), f"{committed} is stale: regenerate the demo"
    x = np.array([float(t) for t in _NUMBER.findall(a)])
    y = np.array([float(t) for t in _NUMBER.findall(b)])
    assert x.shape == y.shape, f"{committed} is stale: regenerate the demo"
    np.testing.assert_allclose(x, y, rtol=rtol, atol=atol, err_msg=f"{committed} is stale: regenerate the demo")
