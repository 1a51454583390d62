"""colorstation validate: simulated validations of the demo pass, broken set-ups fail, sessions resume."""

import json

import numpy as np
import pytest

from colorstation.cli import main
from colorstation.errors import ColorstationError, JournalWarning
from colorstation.measure.journal import checksum
from colorstation.simulate.projector import ProjectorModel
from colorstation.solve.frame import MASK_OFF, SolveOptions
from colorstation.station import Station
from colorstation.validation.measure import JOURNAL_NAME
from colorstation.validation.plan import ValidationError, choose_points, default_margin, parse_pixels
from colorstation.validation.run import simulated_instrument, validate

DEMO = "measurements/demo/scene.toml"
POINTS = 10


@pytest.fixture(scope="module")
def station():
    return Station(DEMO)


def run(station, tmp_path, *, model=None, gain=1.0, noise=0.0, **kw):
    instrument, aimer, stop = simulated_instrument(station.scene, model, gain=gain, noise=noise)
    kw.setdefault("points", POINTS)
    try:
        return validate(station, "sand", "main", tmp_path / "out", instrument, aimer, simulate=True, **kw), instrument
    finally:
        stop()


def test_simulated_validation_of_the_demo_is_within_the_jnd_and_passes(station, tmp_path):
    result, instrument = run(station, tmp_path)
    report = result.report
    assert instrument.readings == POINTS and len(report["points"]) == POINTS
    stats = report["statistics"]["in_gamut"]
    assert stats["count"] >= POINTS - 2
    assert stats["mean"] < 1.0 and stats["max"] < 2.3
    assert report["result"]["passed"] and report["result"]["recommended"]
    assert {p["material"] for p in report["points"]} == {"clay", "primer"}
    html = (tmp_path / "out" / "report.html").read_text()
    assert html.count('<tr class="point">') == POINTS
    assert "✔ Nominal tolerance passed" in html and "exceeded" not in html
    on_disk = json.loads((tmp_path / "out" / "report.json").read_text())
    assert on_disk["result"] == report["result"] and len(on_disk["points"]) == POINTS
    rows = (tmp_path / "out" / "points.csv").read_text().splitlines()
    assert len(rows) == POINTS + 1 and rows[0].startswith("index,u,v,")


def test_out_of_gamut_points_are_judged_against_the_prediction(station, tmp_path):
    frame = station.solve("main", "sand", SolveOptions(out_of_gamut="nearest"))
    v, u = np.nonzero(frame.mask == 2)
    k = int(np.argmax(frame.delta_E[v, u]))  # the fallback pixel furthest from its target
    result, _ = run(station, tmp_path, pixels=[(int(u[k]), int(v[k]))], points=None, out_of_gamut="nearest")
    point = result.report["points"][0]
    assert point["gamut"] == "out_of_gamut" and point["delta_E"] > 2.3
    assert point["delta_E"] == pytest.approx(float(frame.delta_E[v[k], u[k]]), abs=0.5)
    assert point["delta_E_predicted"] < 0.5
    outside = [c for c in result.report["criteria"] if "out of gamut" in c["name"]][0]
    assert outside["count"] == 1 and outside["nominal_result"] == "ok"


def test_a_miscalibrated_instrument_fails_the_report(station, tmp_path):
    result, _ = run(station, tmp_path, gain=1.1)
    assert result.report["statistics"]["in_gamut"]["mean"] > 2.3
    assert not result.report["result"]["passed"]
    assert "✖ Nominal tolerance exceeded" in (tmp_path / "out" / "report.html").read_text()


def test_a_lut_of_another_projector_fails_the_report(station, tmp_path):
    other = ProjectorModel.random(np.random.default_rng(2))  # the truth is not the projector that was measured
    result, _ = run(station, tmp_path, model=other)
    assert result.report["result"]["nominal"] == "Nominal tolerance exceeded"


def test_instrument_noise_moves_the_numbers_but_the_demo_still_passes(station, tmp_path):
    clean, _ = run(station, tmp_path / "clean")
    noisy, _ = run(station, tmp_path / "noisy", noise=0.003)
    a = [p["delta_E"] for p in clean.report["points"]]
    b = [p["delta_E"] for p in noisy.report["points"]]
    assert not np.allclose(a, b) and noisy.report["result"]["passed"]


def test_a_killed_validation_resumes_and_measures_only_the_missing_points(station, tmp_path):
    first, _ = run(station, tmp_path, session=tmp_path / "session")
    journal = tmp_path / "session" / JOURNAL_NAME
    lines = journal.read_bytes().splitlines(keepends=True)
    assert len(lines) == 1 + POINTS + 1  # header, readings, finished
    kept = 4
    journal.write_bytes(b"".join(lines[: 1 + kept]) + lines[1 + kept][:40])  # killed while writing reading 5
    with pytest.warns(JournalWarning, match=r"journal repaired: 40 bytes after .*\(line 6 on\) dropped"):
        second, instrument = run(station, tmp_path, session=tmp_path / "session")
    assert instrument.readings == POINTS - kept
    assert second.outcome.resumed_from == kept and second.outcome.measured_now == POINTS - kept
    assert second.outcome.dropped is not None
    indices = [p["index"] for p in second.report["points"]]
    assert sorted(indices) == list(range(1, POINTS + 1))
    assert np.allclose([p["delta_E"] for p in second.report["points"]], [p["delta_E"] for p in first.report["points"]])
    records = [json.loads(x) for x in journal.read_text().splitlines()]
    assert sum(r["type"] == "reading" for r in records) == POINTS
    third, instrument = run(station, tmp_path, session=tmp_path / "session")
    assert instrument.readings == 0 and third.outcome.resumed_from == POINTS


def test_a_damaged_reading_is_a_validation_error_naming_file_and_line(station, tmp_path):
    run(station, tmp_path, session=tmp_path / "session")
    journal = tmp_path / "session" / JOURNAL_NAME
    lines = journal.read_text().splitlines()
    record = json.loads(lines[2])
    del record["point"]
    record["sum"] = checksum(record)
    journal.write_text("\n".join([*lines[:2], json.dumps(record), *lines[3:-1]]) + "\n")
    with pytest.raises(ValidationError, match="line 3: journal record has no usable reading \\(no field 'point'\\)"):
        run(station, tmp_path, session=tmp_path / "session")


def test_a_session_refuses_other_parameters(station, tmp_path):
    run(station, tmp_path, session=tmp_path / "session")
    with pytest.raises(ColorstationError, match="other parameters") as info:
        run(station, tmp_path, session=tmp_path / "session", points=POINTS + 1)
    assert info.value.key == "--session"


def test_points_are_deterministic_spread_and_clear_of_borders(station):
    frame = station.solve("main", "sand")
    geometry = station.geometry("main")
    names = station.scene.material_names
    a = choose_points(frame, geometry, names, 12)
    assert [p.pixel for p in a] == [p.pixel for p in choose_points(frame, geometry, names, 12)]
    assert [p.pixel for p in a] != [p.pixel for p in choose_points(frame, geometry, names, 12, seed=7)]
    m = default_margin(geometry.width, geometry.height)
    material = np.full(geometry.size, -1)
    material[geometry.index] = geometry.material
    material = material.reshape(geometry.height, geometry.width)
    for p in a:
        u, v = p.pixel
        window = material[v - m : v + m + 1, u - m : u + m + 1]
        assert window.shape == (2 * m + 1, 2 * m + 1)  # inside the image
        assert np.all(window == material[v, u])  # one material all around, on the object
        assert np.all(frame.mask[v - m : v + m + 1, u - m : u + m + 1] == frame.mask[v, u])
    us = np.array([p.pixel[0] for p in a])
    assert np.ptp(us) > geometry.width / 3  # spread, not clustered


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"points": 0}, "--points"),
        ({"points": -3}, "--points"),
        ({"pixels": [(1400, 10)], "points": None}, "--pixels"),
        ({"pixels": [(5, -1)], "points": None}, "--pixels"),
        ({"metric": "de94"}, "--metric"),
    ],
)
def test_bad_input_names_the_field(station, tmp_path, kwargs, key):
    with pytest.raises(ColorstationError) as info:
        run(station, tmp_path, **kwargs)
    assert info.value.key == key


def test_unknown_variant_and_pixel_off_the_object_name_the_field(station, tmp_path):
    instrument, aimer, _ = simulated_instrument(station.scene)
    with pytest.raises(ColorstationError) as info:
        validate(station, "chrome", "main", tmp_path, instrument, aimer, points=4)
    assert info.value.key == "--variant" and "chrome" in str(info.value)
    frame = station.solve("main", "sand")
    v, u = np.nonzero(frame.mask == MASK_OFF)
    with pytest.raises(ColorstationError, match="does not light") as info:
        run(station, tmp_path, pixels=[(int(u[0]), int(v[0]))], points=None)
    assert info.value.key == "--pixels"
    with pytest.raises(ColorstationError) as info:
        parse_pixels("700;525")
    assert info.value.key == "--pixels"


def test_cli_validate_simulated_writes_the_report(tmp_path, capsys):
    out = tmp_path / "validation"
    code = main(
        [
            "validate",
            DEMO,
            "--variant",
            "sand",
            "--projector",
            "main",
            "--points",
            "6",
            "--simulate",
            "--metric",
            "de2000",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert report["metric"] == "CIE 2000" and len(report["points"]) == 6
    assert all(c["metric"] == "CIE 2000" for c in report["criteria"])
    assert json.loads((out / "plan.json").read_text())["points"][0]["pixel"] == report["points"][0]["pixel"]
    assert (out / "main.rgb.png").exists()
    assert capsys.readouterr().out.strip().endswith("report.html")


def test_cli_without_an_instrument_is_an_error(tmp_path, capsys):
    code = main(["validate", DEMO, "--variant", "sand", "--projector", "main", "--out", str(tmp_path)])
    assert code == 2 and "--instrument" in capsys.readouterr().err


def test_simulated_validation_through_an_instrument_simulator_and_its_driver(station, tmp_path):
    instrument, aimer, stop = simulated_instrument(station.scene, instrument_model="cs2000")
    try:
        result = validate(
            station, "sand", "main", tmp_path, instrument, aimer, pixels=[(505, 155), (236, 815)], simulate=True
        )
    finally:
        stop()
    assert result.report["instrument"]["model"] == "cs2000"
    assert [p["pixel"] for p in result.report["points"]] == [[505, 155], [236, 815]]
    assert result.report["statistics"]["in_gamut"]["max"] < 0.5 and result.report["result"]["passed"]


def test_the_simulated_projector_is_the_one_the_lut_names(tmp_path):
    """The demo's rear LUT was measured on an RGB-LED unit (SIMULATED_PROJECTOR = "random seed=2"):
    simulating it with that unit passes, with the lamp unit of the other LUT it fails."""
    two = Station("measurements/demo/two_projectors.toml")
    assert two.scene.projectors["rear"].lut.keywords["SIMULATED_PROJECTOR"] == "random seed=2"
    results = {}
    for name, model in (("named", None), ("lamp", ProjectorModel.default())):
        instrument, aimer, _ = simulated_instrument(two.scene, model, projector="rear")
        results[name] = validate(two, "sand", "rear", tmp_path / name, instrument, aimer, points=6, simulate=True)
    assert results["named"].report["result"]["passed"]
    assert results["named"].report["statistics"]["in_gamut"]["max"] < 1.0
    assert not results["lamp"].report["result"]["passed"]


def test_simulated_projector_names_round_trip_and_bad_ones_are_refused():
    from colorstation.simulate.projector import model_from_spec, model_spec

    rgb = np.random.default_rng(0).random((20, 3))
    for spec, model in (
        (model_spec("random", 2), ProjectorModel.random(np.random.default_rng(2))),
        (model_spec("default"), ProjectorModel.default()),
        (model_spec("default", 5), ProjectorModel.default(5)),
    ):
        np.testing.assert_array_equal(model_from_spec(spec).lens_radiance(rgb), model.lens_radiance(rgb))
    for bad in ("lamp", "random", "default seed=x", "default seed=1 extra"):
        with pytest.raises(ColorstationError, match="SIMULATED_PROJECTOR"):
            model_from_spec(bad, "x.ti3")


def test_a_given_pose_and_lightness_are_validated_and_named_in_the_report(station, tmp_path):
    from colorstation.poses import Pose

    scene_pose = station.scene.projectors["main"].pose
    moved = Pose(scene_pose.rotation, scene_pose.position + np.array([0.03, 0.0, -0.02]))
    instrument, aimer, _ = simulated_instrument(station.scene, projector="main")
    result = validate(
        station,
        "sand",
        "main",
        tmp_path / "moved",
        instrument,
        aimer,
        points=6,
        simulate=True,
        pose=moved,
        lightness=(1.0, -3.0),
    )
    report = result.report
    assert report["pose"]["given"] and report["pose"]["position"] == pytest.approx(list(moved.position))
    assert report["lightness"] == {"S_g": 1.0, "A_g": -3.0, "A_g_auto": False}
    assert report["result"]["passed"]  # the simulator lights the object from that pose
    nominal_L = [p["nominal_Lab"][0] for p in report["points"] if p["material"] == "clay"]
    assert nominal_L and all(L == pytest.approx(64.0 - 3.0, abs=1e-6) for L in nominal_L)  # eq. 6 offset
    assert "as reviewed" in (tmp_path / "moved" / "report.html").read_text()


def test_cli_validate_solves_with_the_auto_offset_and_reports_it(tmp_path, capsys):
    """``--lightness-offset auto`` (Siegl eq. 7–8): the points' nominal L* carry the offset the solve chose."""
    from scene_factory import build_scene

    scene = build_scene(tmp_path / "scene", variants={"dark": {"clay": "lab = [4.0, 3.0, 2.0]"}})
    out = tmp_path / "validation"
    cmd = ["validate", str(scene), "--variant", "dark", "--projector", "main", "--points", "6", "--simulate"]
    assert main([*cmd, "--lightness-offset", "auto", "--out", str(out), "--quiet"]) in (0, 1)
    report = json.loads((out / "report.json").read_text())
    lightness = report["lightness"]
    want = Station(scene).lightness_offset(["main"], "dark", SolveOptions(lightness_offset="auto"), {})
    assert lightness["A_g_auto"] is True and lightness["A_g"] > 0
    assert lightness["A_g"] == pytest.approx(want, abs=1e-6)
    clay = [p["nominal_Lab"][0] for p in report["points"] if p["material"] == "clay"]
    assert clay and all(L == pytest.approx(4.0 + want, abs=1e-6) for L in clay)
