"""`colorstation measure ambient`: E_up = π L / (ρ w) from the white tile, the journaled session, the drift rule."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from scene_factory import build_scene

from colorstation.cli import main
from colorstation.colorimetry import spectral_to_XYZ
from colorstation.errors import MeasurementError
from colorstation.io.spectrum_files import read_spectrum
from colorstation.measure.ambient import illuminance, irradiance_from_tile, room_drift, tile_radiance
from colorstation.scene import load_scene
from colorstation.spectra import WAVELENGTHS

CLI = "import sys; from colorstation.cli import main; sys.exit(main(sys.argv[1:]))"


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return build_scene(tmp_path_factory.mktemp("ambient"), grid=3)


def test_irradiance_of_a_known_spectrum():
    # a grey-ish tile under a flat 0.01 W m⁻² nm⁻¹ room: L = ρ E / π, so π L / ρ gives the room back
    rho = np.linspace(0.8, 0.9, WAVELENGTHS.size)
    E = np.full(WAVELENGTHS.size, 0.01)
    L = rho * E / np.pi
    assert np.allclose(irradiance_from_tile(L, rho), E, rtol=1e-12)
    # a tile facing sideways with floor_ratio 0.3 sees w = 0.5 + 0.3 · 0.5 = 0.65 of E_up
    assert np.allclose(irradiance_from_tile(0.65 * L, rho, 0.65), E, rtol=1e-12)
    assert np.allclose(tile_radiance(E, rho, 0.65), 0.65 * L)
    # 683 lm/W at 555 nm: the flat room's illuminance from the CMFs' integral (ȳ sums to ≈ 21.37 at 5 nm steps)
    assert illuminance(E) == pytest.approx(spectral_to_XYZ(E)[1])
    assert illuminance(E) == pytest.approx(683.0 * 0.01 * 5 * 21.37, rel=0.01)


def test_a_dark_tile_or_a_tile_facing_away_is_refused():
    L = np.full(WAVELENGTHS.size, 1e-3)
    with pytest.raises(MeasurementError, match="tile reflectance"):
        irradiance_from_tile(L, np.full(WAVELENGTHS.size, 0.01))
    with pytest.raises(MeasurementError, match="--facing"):
        irradiance_from_tile(L, np.full(WAVELENGTHS.size, 0.9), 0.0)


def test_drift_rule():
    rho = np.full(WAVELENGTHS.size, 0.9)
    E = np.full(WAVELENGTHS.size, 0.01)
    white = spectral_to_XYZ(E) / np.pi  # a perfect diffuser under the same room
    same = room_drift(E, E * 1.0001, rho, white)
    assert same.delta_E < 0.05 and not same.drifted
    brighter = room_drift(E, E * 1.1, rho, white)
    assert brighter.drifted and brighter.delta_E > 1 and brighter.lux_now == pytest.approx(1.1 * brighter.lux_before)
    assert not room_drift(E, E * 1.1, rho, white, threshold=10).drifted
    warmer = E * np.linspace(0.8, 1.2, WAVELENGTHS.size)  # the same lux, another colour
    assert room_drift(E, warmer, rho, white).drifted
    assert "drifted" in brighter.describe() and "threshold 1" in brighter.describe()
    with pytest.raises(MeasurementError):
        room_drift(E, E, rho, white, threshold=-1)


def test_simulated_session_reads_the_scene_room_back(scene, tmp_path, capsys):
    session = tmp_path / "s"
    argv = ["measure", "ambient", "--scene", str(scene), "--simulate", "--session", str(session), "--quiet"]
    assert main(argv) == 0
    out = capsys.readouterr()
    assert out.out.strip() == f'[ambient] irradiance = "{(session / "ambient.csv").resolve()}"'
    assert "ΔE*ab 0.00" in out.err and "within" in out.err
    room = load_scene(scene).ambient.irradiance
    E = read_spectrum(session / "ambient.csv", "irradiance").resampled()
    assert np.allclose(E, room, rtol=0.01, atol=1e-6 * room.max())
    # run again: all journaled, nothing read
    assert main(argv) == 0
    assert "(3 from earlier runs, 0 now)" in capsys.readouterr().err
    # other parameters are refused, naming them
    assert main(argv + ["--repeat", "5"]) != 0
    assert "repeat" in capsys.readouterr().err


def test_a_changed_room_and_a_sideways_tile(scene, tmp_path, capsys):
    session = tmp_path / "s"
    argv = ["measure", "ambient", "--scene", str(scene), "--simulate", "--quiet", "--simulate-scale", "1.2"]
    assert main(argv + ["--session", str(session), "--facing", "1,0,0"]) == 0
    err = capsys.readouterr().err
    assert "drifted" in err
    E = read_spectrum(session / "ambient.csv", "irradiance").resampled()
    assert np.allclose(E, 1.2 * load_scene(scene).ambient.irradiance, rtol=0.01)
    # a looser threshold: the same room counts as unchanged
    assert (
        main(argv[:-2] + ["--session", str(tmp_path / "t"), "--simulate-scale", "1.2", "--drift-threshold", "50"]) == 0
    )
    assert "within" in capsys.readouterr().err


def test_bad_options_are_named(scene, tmp_path, capsys):
    base = ["measure", "ambient", "--scene", str(scene), "--session", str(tmp_path / "s")]
    assert main(base) != 0
    assert "--instrument" in capsys.readouterr().err
    assert main(base + ["--simulate", "--facing", "0,0"]) != 0
    assert "--facing" in capsys.readouterr().err
    dark = tmp_path / "dark.csv"
    dark.write_text("wavelength_nm,value\n380,0.01\n780,0.01\n")
    assert main(base + ["--simulate", "--tile", str(dark)]) != 0
    assert "tile reflectance" in capsys.readouterr().err


def test_killed_session_resumes(scene, tmp_path):
    session = tmp_path / "s"
    argv = [sys.executable, "-c", CLI, "measure", "ambient", "--scene", str(scene), "--simulate"]
    argv += ["--session", str(session), "--repeat", "6", "--simulate-seconds", "0.4"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    journal = session / "journal.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not journal.exists() or journal.read_text().count('"type":"reading"') < 2):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    taken = journal.read_text().count('"type":"reading"')
    assert 2 <= taken < 6 and not (session / "ambient.csv").exists()
    done = subprocess.run(argv[:-2] + ["--simulate-seconds", "0"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"({taken} from earlier runs, {6 - taken} now)" in done.stderr
    assert (session / "ambient.csv").is_file()


def test_a_station_under_a_re_read_room_solves_as_a_scene_with_that_room(scene, tmp_path):
    from dataclasses import replace

    from colorstation.station import Station

    station = Station(scene, lut_model="off")  # grid 3 would fit the LUT model (a minute); not what is tested
    name, variant = next(iter(station.scene.projectors)), next(iter(station.scene.variants))
    before = station.solve(name, variant, scale=0.2)
    E = 3.0 * station.scene.ambient.irradiance
    moved = station.under_room(E)
    assert moved.caster is station.caster and moved.scene.white is station.scene.white
    after = moved.solve(name, variant, scale=0.2)
    # the same scene loaded with that room from the start
    relit = replace(station.scene, ambient=replace(station.scene.ambient, irradiance=E))
    fresh = Station(relit, lut_model="off").solve(name, variant, scale=0.2)
    on = np.isfinite(after.delta_E)
    assert on.any()
    assert np.allclose(after.rgb[on], fresh.rgb[on], atol=1e-5)
    assert np.allclose(after.delta_E[on], fresh.delta_E[on], atol=1e-4)
    # more room light, less projector light for the same colours
    assert np.nanmean(after.rgb[on]) < np.nanmean(before.rgb[on])
    # the original station is untouched
    assert np.allclose(station.solve(name, variant, scale=0.2).rgb[on], before.rgb[on], atol=1e-6)
