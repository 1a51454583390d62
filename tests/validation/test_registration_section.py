"""The validation report's registration section (Table 2 style) from a registration report.json."""

import json

import pytest

from colorstation.cli import main
from colorstation.errors import ColorstationError
from colorstation.register.files import report_dict
from colorstation.register.robust import register
from colorstation.simulate.registration import simulate_registration
from colorstation.validation.registration import load_registration_section, render_registration_html

DEMO = "measurements/demo/scene.toml"


@pytest.fixture(scope="module")
def registration_report(tmp_path_factory):
    sim = simulate_registration(3, n_files=2)
    reg = register(sim.sets, sim.lens)
    data = report_dict(
        reg,
        sim.sets,
        projector="main",
        scene="scene.toml",
        solve_intrinsics=False,
        placing_noise_px=0.4,
        units_scale=1.0,
        poses={s.label: f"{s.label}.pose.json" for s in sim.sets},
        offsets={},
    )
    path = tmp_path_factory.mktemp("registration") / "report.json"
    path.write_text(json.dumps(data))
    return sim, path


def test_section_per_pose_statistics_and_misplaced_points(registration_report):
    sim, path = registration_report
    section = load_registration_section(path)
    by_file = {f["file"]: f for f in section["files"]}
    assert set(by_file) == {"pose1", "pose2"}
    assert by_file["pose1"]["misplaced"] == [sim.misplaced[0][1]] and by_file["pose2"]["misplaced"] == []
    assert by_file["pose1"]["px"]["count"] == 15 and by_file["pose2"]["px"]["count"] == 16
    # 0.4 px of placing noise at ~2 m and f ≈ 1700 px: well under a millimetre on the surface
    assert 0.1 < by_file["pose2"]["px"]["mean"] < 0.8
    assert 0.1 < by_file["pose2"]["mm"]["mean"] < 1.0
    html = render_registration_html(section)
    assert "<h2>Registration — main</h2>" in html
    assert html.count("<tr><td>pose") == 2 + 32  # two pose rows, one row per point
    assert f'<td>{sim.misplaced[0][1]}</td><td><span class="ko">misplaced</span>' in html


def test_not_a_registration_report_names_the_file(tmp_path):
    bad = tmp_path / "report.json"
    bad.write_text(json.dumps({"points": [{"name": "f00"}]}))
    with pytest.raises(ColorstationError, match=r"report.json: points: not a registration report"):
        load_registration_section(bad)


def test_validate_adds_the_registration_section(registration_report, tmp_path):
    _, path = registration_report
    out = tmp_path / "validation"
    argv = ["validate", DEMO, "--variant", "sand", "--projector", "main", "--points", "4", "--simulate"]
    assert main([*argv, "--registration", str(path), "--out", str(out), "--quiet"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert {f["file"] for f in report["registration"]["files"]} == {"pose1", "pose2"}
    assert len(report["points"]) == 4
    assert "<h2>Registration — main</h2>" in (out / "report.html").read_text()


def test_validate_with_a_bad_registration_file_fails_before_measuring(tmp_path, capsys):
    out = tmp_path / "validation"
    argv = ["validate", DEMO, "--variant", "sand", "--projector", "main", "--simulate", "--out", str(out)]
    assert main([*argv, "--registration", str(tmp_path / "missing.json")]) == 2
    assert "missing.json: file not found" in capsys.readouterr().err
    assert not (out / "report.json").exists()
