"""`colorstation measure uniformity`: the journaled spot session, its file, its report; the file's reader and fit."""

import json

import numpy as np
import pytest
from falloff_factory import PIXEL_P, falloff_projector, write_uniformity_file
from scene_factory import INTRINSICS, RESOLUTION, SPECTRA, build_scene

from colorstation.cli import main
from colorstation.errors import MeasurementError, SceneError
from colorstation.geometry.camera import Intrinsics
from colorstation.io.uniformity import load_uniformity
from colorstation.lut.uniformity import fit_falloff
from colorstation.measure.uniformity_plan import lattice_pixels, parse_lattice, wall_geometry
from colorstation.measure.uniformity_report import uniformity_cells
from colorstation.scene import load_scene

INTR = Intrinsics(*RESOLUTION, **INTRINSICS)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return build_scene(tmp_path_factory.mktemp("uniformity"), grid=3)


def test_lattice_reaches_the_edges_and_adds_the_measurement_pixel():
    pixels = lattice_pixels(INTR, parse_lattice("5x4"), PIXEL_P)
    assert len(pixels) == 21
    assert pixels[:, 0].min() == 0 and pixels[:, 0].max() == 1399 and pixels[:, 1].max() == 1049
    assert tuple(pixels[-1]) == PIXEL_P
    for bad in ("5", "1x5", "5x99", "axb"):
        with pytest.raises(MeasurementError, match="--lattice"):
            parse_lattice(bad)


def test_wall_geometry_is_a_plane_facing_the_projector():
    d, cos = wall_geometry(INTR, np.array([[699.5, 524.5], [0.0, 0.0]]), 2.0)
    assert d[0] == pytest.approx(2.0) and cos[0] == pytest.approx(1.0)
    x, y = (0 - 699.5) / 1650, (0 - 524.5) / 1650
    assert cos[1] == pytest.approx(1 / np.sqrt(1 + x * x + y * y)) and d[1] * cos[1] == pytest.approx(2.0)


def test_fit_recovers_the_falloff_between_lattice_pixels(tmp_path):
    projector = falloff_projector()
    write_uniformity_file(tmp_path / "u.ti3", projector, INTR, noise=0.002)
    m = load_uniformity(tmp_path / "u.ti3")
    assert len(m) == 26 * 4
    falloff = fit_falloff(m, SPECTRA["tile"], PIXEL_P, *RESOLUTION)
    rng = np.random.default_rng(5)
    pixels = rng.uniform([0, 0], RESOLUTION, (200, 2))
    true = projector.vignetting(pixels) / projector.vignetting(np.array([PIXEL_P]))
    band = slice(8, 70)  # 420–725 nm, where the lamp gives light
    assert np.max(np.abs(falloff.ratio(pixels)[:, band] / true[:, band] - 1)) < 0.01
    assert np.allclose(falloff.ratio(np.array([PIXEL_P])), 1.0)


def test_a_file_with_too_few_pixels_or_bad_rows_is_refused(tmp_path):
    projector = falloff_projector()
    write_uniformity_file(tmp_path / "u.ti3", projector, INTR)
    text = (tmp_path / "u.ti3").read_text()
    lines = text.splitlines()
    header = lines.index("BEGIN_DATA") + 1
    row = lines[header].split()
    row[3] = "-1"  # DISTANCE
    (tmp_path / "bad.ti3").write_text("\n".join(lines[:header] + [" ".join(row)] + lines[header + 1 :]) + "\n")
    with pytest.raises(MeasurementError, match="DISTANCE") as err:
        load_uniformity(tmp_path / "bad.ti3")
    assert "bad.ti3" in str(err.value)
    m = load_uniformity(tmp_path / "u.ti3")
    keep = np.all(m.pixel == m.pixel[0], axis=1)
    from colorstation.io.uniformity import UniformityMeasurement

    one = UniformityMeasurement(m.pixel[keep], m.distance[keep], m.cos_incidence[keep], m.rgb[keep], m.radiance[keep])
    with pytest.raises(MeasurementError, match="distinct pixels"):
        fit_falloff(one, SPECTRA["tile"], PIXEL_P, *RESOLUTION)


def test_scene_names_a_missing_uniformity_file(scene, tmp_path):
    text = scene.read_text().replace(
        'pose = "pose.json"\n',
        'pose = "pose.json"\nuniformity = { measurement = "nope.ti3", reflectance = "tile.csv" }\n',
        1,
    )
    bad = scene.parent / "bad_uniformity.toml"
    bad.write_text(text)
    with pytest.raises(SceneError, match="uniformity.measurement"):
        load_scene(bad)
    # before `measure uniformity` has written it, the measuring commands still read the scene
    assert load_scene(bad, require_measurements=False).projectors["main"].uniformity is None


def test_simulated_session_writes_the_file_and_report_and_resumes(scene, tmp_path, capsys):
    session = tmp_path / "s"
    argv = ["measure", "uniformity", "--scene", str(scene), "--lattice", "3x3", "--simulate", "--session", str(session)]
    assert main(argv + ["--quiet"]) == 0
    out = capsys.readouterr()
    assert str(session / "uniformity.ti3") in out.out and "aim the instrument" in out.err
    m = load_uniformity(session / "uniformity.ti3")
    assert len(m) == 10 * 4  # 3 × 3 and the measurement pixel, each at white, red, green, blue
    assert np.allclose(m.distance * m.cos_incidence, 2.0)
    report = json.loads((session / "uniformity_report.json").read_text())
    assert report["summary"]["cells"] == 10 and not report["summary"]["pass"]
    assert 70 < report["summary"]["min_Y_percent"] < 80  # the simulated vignetting: 72 % in the top corners
    assert (session / "uniformity.html").read_text().count("<td") == 9
    # run again: everything is journaled, nothing is measured
    assert main(argv + ["--quiet"]) == 0
    assert "(40 from earlier runs, 0 now)" in capsys.readouterr().err
    # other parameters are refused, naming them
    assert main(argv[:4] + ["--lattice", "4x4", "--simulate", "--session", str(session)]) != 0
    assert "lattice" in capsys.readouterr().err


def test_killed_session_resumes_with_only_the_missing_spots(scene, tmp_path, capsys):
    session = tmp_path / "s"
    argv = ["measure", "uniformity", "--scene", str(scene), "--lattice", "2x2", "--simulate", "--session", str(session)]
    assert main(argv + ["--quiet"]) == 0
    capsys.readouterr()
    journal = session / "journal.jsonl"
    lines = journal.read_text().splitlines()
    # a crash mid-session: the result is gone, the last reading torn half-way
    (session / "uniformity.ti3").unlink()
    journal.write_text("\n".join(lines[:6]) + "\n" + lines[6][:40])
    assert main(argv + ["--quiet"]) == 0
    assert "(5 from earlier runs, 15 now)" in capsys.readouterr().err
    assert len(load_uniformity(session / "uniformity.ti3")) == 20


def test_report_cells_compare_with_the_reference(tmp_path, capsys):
    write_uniformity_file(tmp_path / "u.ti3", falloff_projector(), INTR)
    cells = uniformity_cells(load_uniformity(tmp_path / "u.ti3"), PIXEL_P)
    ref = [c for c in cells if c.reference]
    assert len(ref) == 1 and ref[0].pixel == PIXEL_P and ref[0].delta_Y_percent == 0
    top = [c for c in cells if c.pixel[1] == 0 and c.pixel[0] in (0, 1399)]
    assert all(c.Y_percent < 80 and not c.passed for c in top)
    assert all(0 < c.delta_E < 2 for c in top)  # the falloff's colour shift, at equal luminance
    assert main(["measure", "uniformity-report", str(tmp_path / "u.ti3"), "--out", str(tmp_path / "r")]) == 0
    assert (tmp_path / "r" / "uniformity.html").is_file()
