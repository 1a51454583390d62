"""Table 1 on the station: several poses, methods and projectors in one resumable session."""

import json
from dataclasses import replace

import numpy as np
import pytest
from two_projector_factory import POSES, build_two_projector_scene

from colorstation.cli import main
from colorstation.instruments.base import Reading
from colorstation.measure.journal import Journal
from colorstation.poses import look_at, save_pose
from colorstation.station import Station
from colorstation.validation.plan import ValidationError
from colorstation.validation.table import parse_methods, plan_runs, validate_table
from colorstation.validation.table_report import build_table_report

VARIANTS = {"sand": {"clay": "lab = [58.0, 8.0, 20.0]", "primer": "lab = [62.0, -3.0, 6.0]"}}
SIDE = look_at((-0.6, -0.6, 1.5), (-0.2, 0.1, 0.0), up=(0, 1, 0))


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    directory = tmp_path_factory.mktemp("table")
    path = build_two_projector_scene(directory, VARIANTS, box=False, scale=0.12)
    save_pose(POSES["a"], directory / "front.json")
    save_pose(SIDE, directory / "side.json")
    return path


@pytest.fixture(scope="module")
def table(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("table_out")
    station = Station(scene)
    poses = {"front": POSES["a"], "side": SIDE}
    report = validate_table(
        station, "sand", ["a"], poses, ["lut", "matrix", "none"], out, points=6, simulate=True, pdf=True
    )
    return station, poses, out, report


def test_table_has_a_row_per_pose_and_method_and_a_summary(table):
    _, _, out, report = table
    assert [(r["pose"], r["method"]) for r in report["table"]] == [
        (p, m) for p in ("front", "side") for m in ("lut", "matrix", "none")
    ]
    assert [r["method"] for r in report["summary"]] == ["lut", "matrix", "none"]
    assert all(r["points"] == 6 for r in report["table"])
    for pose in ("front", "side"):  # the same pixels for every method of a pose
        got = [[p["pixel"] for p in report["points"] if (p["pose"], p["method"]) == (pose, m)] for m in ("lut", "none")]
        assert got[0] == got[1]
    for pose in ("front", "side"):
        for method in ("lut", "matrix", "none"):
            assert (out / pose / method / "a.rgb.png").is_file() and (out / pose / method / "plan.json").is_file()


def test_predictions_are_honest_for_every_method(table):
    _, _, _, report = table
    by = {(r["pose"], r["method"]): r for r in report["table"]}
    for (pose, method), r in by.items():
        measured, predicted = r["measured_76"]["mean"], r["predicted_76"]["mean"]
        assert abs(measured - predicted) <= 0.2 * measured + 0.2, (pose, method)
        assert r["honest"]
    for pose in ("front", "side"):
        assert by[pose, "matrix"]["measured_76"]["mean"] > 2 * by[pose, "lut"]["measured_76"]["mean"]
        assert by[pose, "none"]["measured_76"]["mean"] > 2.0
    assert report["result"]["passed"]
    assert report["design"] == "D50 at 100 lx"


def test_report_files_are_self_contained(table):
    _, _, out, report = table
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 5  # bars, a*b*, histogram, one picture per pose
    assert "<script" not in html and "http://" not in html and "https://" not in html
    assert "Table 1" in html and "D50 at 100 lx" in html
    assert (out / "report.pdf").read_bytes().startswith(b"%PDF")
    saved = json.loads((out / "report.json").read_text())
    assert saved["table"] == report["table"]
    lines = (out / "points.csv").read_text().splitlines()
    assert len(lines) == 1 + len(report["points"]) and lines[0].startswith("index,pose,method")


def test_a_station_that_says_exact_fails_its_own_report(table):
    station, poses, _, report = table
    runs = plan_runs(station, "sand", ["a"], poses, ["lut", "matrix", "none"], points=6)
    readings = {}  # the session's readings, by point number
    with Journal(table[2] / "journal.jsonl") as journal:
        for record in journal.records:
            if record.get("type") == "reading":
                readings[record["point"]] = Reading.from_json(record["reading"])
    for run in runs:
        if run.method == "matrix":
            run.points = [replace(p, predicted_Lab=p.nominal_Lab) for p in run.points]  # "exact"
    info = {k: report[k] for k in ("methods",)}
    lying = build_table_report(runs, readings, station.scene, "CIE 1976", info)
    assert not lying["result"]["passed"]
    failed = [c for c in lying["criteria"] if c["status"] == "ko"]
    assert failed and all("matrix" in c["name"] and "honesty" in c["name"] for c in failed)


def test_the_session_resumes_from_its_journal(table, scene):
    station, poses, out, report = table
    again = validate_table(station, "sand", ["a"], poses, ["lut", "matrix", "none"], out, points=6, simulate=True)
    assert again["session"]["measured_now"] == 0
    assert again["session"]["resumed_from"] == len(report["points"])
    assert again["table"] == report["table"]


def test_a_split_measures_the_partners_light(scene, tmp_path):
    station = Station(scene)
    report = validate_table(station, "sand", ["a", "b"], {"scene": None}, ["lut"], tmp_path, points=10, simulate=True)
    lit = [p for p in report["points"] if p["partner_lit"]]
    assert lit, "no point in the overlap"
    gaps = np.array([p["honesty_gap"] for p in report["points"]])
    assert np.all(gaps < 1.0)
    assert report["table"][0]["honest"]


def test_cli_runs_poses_and_methods(scene, tmp_path, capsys):
    d = scene.parent
    argv = ["validate", str(scene), "--variant", "sand", "--projector", "a", "--simulate", "--points", "4"]
    argv += ["--pose", f"front={d / 'front.json'}", "--pose", f"side={d / 'side.json'}"]
    argv += ["--methods", "lut,none", "--out", str(tmp_path), "--quiet"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "PASSED" in err and "side" in err
    report = json.loads((tmp_path / "report.json").read_text())
    assert [r["method"] for r in report["summary"]] == ["lut", "none"]


def test_bad_methods_and_a_baseline_split_are_refused(scene, tmp_path):
    with pytest.raises(ValidationError) as err:
        parse_methods("lut,fancy")
    assert err.value.key == "--methods"
    with pytest.raises(ValidationError) as err:
        plan_runs(Station(scene), "sand", ["a", "b"], {"scene": None}, ["matrix"], points=4)
    assert err.value.key == "--methods"
