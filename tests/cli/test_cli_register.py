"""`colorstation register` end to end on a simulated station: files per contract, misplaced points named."""

import json

import numpy as np
import pytest

from colorstation.cli import main
from colorstation.geometry.camera import Intrinsics
from colorstation.poses import load_pose, look_at, projector_from_target, save_pose
from colorstation.scene import load_scene
from colorstation.simulate.registration import landing_error, simulate_registration, write_case


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    directory = tmp_path_factory.mktemp("register")
    sim = simulate_registration(7, n_files=2)
    return sim, write_case(directory, sim)


def _register(case, out, *extra):
    _, files = case
    argv = ["register", str(files["scene"]), "--projector", "main", "--out", str(out)]
    for p in files["points"]:
        argv += ["--points", str(p)]
    return main(argv + list(extra))


def test_solve_intrinsics_writes_poses_lens_and_report(case, tmp_path, capsys):
    sim, _ = case
    assert _register(case, tmp_path / "out", "--solve-intrinsics") == 0
    captured = capsys.readouterr()
    (label, name) = sim.misplaced[0]
    assert f"{name} ({label}) is " in captured.err and "place it again" in captured.err
    lens_data = json.loads((tmp_path / "out" / "intrinsics.json").read_text())
    assert set(lens_data) >= {"fx", "fy", "cx", "cy", "distortion", "resolution"}
    assert len(lens_data["distortion"]) == 5 and lens_data["resolution"] == [1400, 1050]
    assert "misplaced" in (tmp_path / "out" / "registration.html").read_text()
    lens = Intrinsics(
        *lens_data["resolution"],
        lens_data["fx"],
        lens_data["fy"],
        lens_data["cx"],
        lens_data["cy"],
        tuple(lens_data["distortion"]),
    )
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    points = {(p["file"], p["name"]): p for p in report["points"]}
    assert len(points) == 32
    assert all(set(p) >= {"file", "name", "reprojection_px", "used"} for p in points.values())
    assert [k for k, p in points.items() if not p["used"]] == sim.misplaced
    assert points[sim.misplaced[0]]["reprojection_px"] > 5.0
    for i, s in enumerate(sim.sets):
        pose = load_pose(tmp_path / "out" / f"{s.label}.pose.json")
        mm = landing_error(sim.lens, sim.poses[i], lens, pose, *sim.checks[i]) * 1000.0
        assert mm.mean() <= 0.6 and mm.max() <= 2.0, (s.label, mm.mean(), mm.max())


def test_pose_only_keeps_the_scene_lens_and_writes_no_intrinsics(case, tmp_path):
    assert _register(case, tmp_path / "out") == 0
    assert not (tmp_path / "out" / "intrinsics.json").exists()
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["lens_terms_fitted"] == [] and report["solve_intrinsics"] is False
    assert {f["file"] for f in report["files"]} == {"pose1", "pose2"}


def test_body_pose_stores_the_eq1_transform(case, tmp_path):
    sim, _ = case
    target = look_at(sim.poses[0].position + [0.1, 0.05, 0.2], [0.0, 0.0, 0.0])
    save_pose(target, tmp_path / "body.json")
    assert _register(case, tmp_path / "out", "--body-pose", str(tmp_path / "body.json")) == 0
    offset = load_pose(tmp_path / "out" / "pose1.target_to_projector.json")
    registered = load_pose(tmp_path / "out" / "pose1.pose.json")
    # eq. 2 from the tracked target gives back the registered pose
    again = projector_from_target(target, offset)
    np.testing.assert_allclose(again.position, registered.position, atol=1e-9)
    np.testing.assert_allclose(again.rotation, registered.rotation, atol=1e-9)
    assert not (tmp_path / "out" / "pose2.target_to_projector.json").exists()


def test_bad_csv_is_an_error_naming_file_line_and_column(case, tmp_path, capsys):
    _, files = case
    bad = tmp_path / "bad.csv"
    bad.write_text("name,u,v,x,y,z\nf00,1,2,3,4,5\nf01,1,2,3,four,5\n")
    code = main(
        ["register", str(files["scene"]), "--projector", "main", "--points", str(bad), "--out", str(tmp_path / "o")]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert f"{bad}: line 3, column y: 'four' is not a number" in err
    assert not (tmp_path / "o").exists()


def test_unknown_projector(case, tmp_path, capsys):
    _, files = case
    argv = [
        "register",
        str(files["scene"]),
        "--projector",
        "left",
        "--points",
        str(files["points"][0]),
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 2
    assert "no projector 'left'" in capsys.readouterr().err


def test_scene_fiducials_table(case):
    sim, files = case
    scene = load_scene(files["scene"], require_measurements=False)
    assert len(scene.fiducials) == 32
    np.testing.assert_allclose(scene.fiducials["f00"], sim.sets[0].xyz[0], atol=1e-6)


def test_scene_fiducial_of_wrong_length_is_named(case, tmp_path):
    from colorstation.errors import SceneError

    _, files = case
    text = files["scene"].read_text().replace("[fiducials]\n", "[fiducials]\nbroken = [1.0, 2.0]\n")
    for name in ("mockup.obj", "grey.csv", "pose.json"):
        (tmp_path / name).write_bytes((files["scene"].parent / name).read_bytes())
    (tmp_path / "scene.toml").write_text(text)
    with pytest.raises(SceneError, match="fiducials.broken.*3 numbers"):
        load_scene(tmp_path / "scene.toml", require_measurements=False)


def test_a_point_that_disagrees_with_the_scene_fiducial_is_reported(case, tmp_path, capsys):
    sim, files = case
    text = files["points"][0].read_text().splitlines()
    name, u, v, x, y, z = text[1].split(",")
    text[1] = ",".join([name, u, v, f"{float(x) + 0.004:.6f}", y, z])
    moved = tmp_path / "pose1.csv"
    moved.write_text("\n".join(text) + "\n")
    argv = [
        "register",
        str(files["scene"]),
        "--projector",
        "main",
        "--points",
        str(moved),
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(argv) == 0
    assert f"{moved}: {name} is 4.0 mm from the scene's fiducials.{name}" in capsys.readouterr().err


def test_check_placements_are_reported_not_fitted(case, tmp_path):
    from colorstation.geometry.camera import project_points
    from colorstation.register.points import write_points

    sim, files = case
    xyz, _ = sim.checks[0]
    uv, _ = project_points(sim.lens, sim.poses[0], xyz[:8])
    write_points(tmp_path / "check1.csv", [f"c{k}" for k in range(8)], uv, xyz[:8])
    assert _register(case, tmp_path / "out", "--solve-intrinsics", "--check", str(tmp_path / "check1.csv")) == 0
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    checks = report["checks"]
    assert [c["name"] for c in checks] == [f"c{k}" for k in range(8)] and {c["file"] for c in checks} == {"pose1"}
    assert all(c["reprojection_mm"] < 2.0 for c in checks)  # exact placements: only the fit's error remains
    assert all(p["name"][0] == "f" for p in report["points"])  # not fitted
    html = (tmp_path / "out" / "registration.html").read_text()
    assert "Check points" in html


def test_scene_lens_from_a_file_and_its_errors(case, tmp_path):
    from colorstation.errors import SceneError

    _, files = case
    for name in ("mockup.obj", "grey.csv", "pose.json"):
        (tmp_path / name).write_bytes((files["scene"].parent / name).read_bytes())
    lens = {
        "fx": 1705.0,
        "fy": 1701.0,
        "cx": 711.0,
        "cy": 549.0,
        "distortion": [-0.08, 0.1, 0, 0, 0],
        "resolution": [1400, 1050],
    }
    (tmp_path / "lens.json").write_text(json.dumps(lens))
    text = files["scene"].read_text()
    start = text.index("intrinsics = {")
    text = text[:start] + 'intrinsics = "lens.json"' + text[text.index("\n", start) :]
    (tmp_path / "scene.toml").write_text(text)
    with pytest.raises(SceneError, match="distortion: given here and in lens.json"):
        load_scene(tmp_path / "scene.toml", require_measurements=False)
    (tmp_path / "scene.toml").write_text(text.replace("\ndistortion = [", "\n# distortion = ["))
    intr = load_scene(tmp_path / "scene.toml", require_measurements=False).projectors["main"].intrinsics
    assert (intr.fx, intr.cy, intr.distortion[0]) == (1705.0, 549.0, -0.08)
    (tmp_path / "lens.json").write_text(json.dumps({**lens, "resolution": [1920, 1080]}))
    with pytest.raises(SceneError, match=r"lens.json: resolution: resolution \[1920, 1080\] is not the projector's"):
        load_scene(tmp_path / "scene.toml", require_measurements=False)
