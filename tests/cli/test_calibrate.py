"""`colorstation calibrate target`: eq. 1 written as a pose file, eq. 2 recovers the projector."""

import json

import numpy as np
import pytest

from colorstation.cli import main
from colorstation.poses import Pose, load_pose, look_at, projector_from_target, save_pose


@pytest.fixture
def poses(tmp_path):
    projector = look_at([0.3, -1.8, 0.6], [0.0, 0.0, 0.3])
    target = look_at([0.25, -1.7, 0.75], [1.0, 0.5, 2.0])
    save_pose(projector, tmp_path / "P.json")
    save_pose(target, tmp_path / "T.json")
    return projector, target


def _run(tmp_path, out="X.json", projector="P.json", target="T.json"):
    return main(
        [
            "calibrate",
            "target",
            "--projector-pose",
            str(tmp_path / projector),
            "--target-pose",
            str(tmp_path / target),
            "--out",
            str(tmp_path / out),
        ]
    )


def test_eq1_round_trip_through_eq2(tmp_path, poses, capsys):
    projector, target = poses
    assert _run(tmp_path) == 0
    assert "written to" in capsys.readouterr().out
    offset = load_pose(tmp_path / "X.json")
    # golden: C_Tar→P = R_Tarᵀ (C_P − C_Tar), R_Tar→P = R_Tarᵀ R_P
    np.testing.assert_allclose(offset.position, target.rotation.T @ (projector.position - target.position), atol=1e-12)
    np.testing.assert_allclose(offset.rotation, target.rotation.T @ projector.rotation, atol=1e-12)
    back = projector_from_target(target, offset)
    np.testing.assert_allclose(back.rotation, projector.rotation, atol=1e-12)
    np.testing.assert_allclose(back.position, projector.position, atol=1e-12)


def test_identical_poses_give_identity(tmp_path, poses):
    assert _run(tmp_path, target="P.json") == 0
    offset = load_pose(tmp_path / "X.json")
    np.testing.assert_allclose(offset.rotation, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(offset.position, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "content, message",
    [
        ("{", "not valid JSON"),
        ('{"rotation": [[1,0,0],[0,1,0],[0,0,1]]}', "missing 'position'"),
        ('{"rotation": [[1,0,0],[0,2,0],[0,0,1]], "position": [0,0,0]}', "not orthonormal"),
        ('{"rotation": [[1,0,0],[0,1,0],[0,0,-1]], "position": [0,0,0]}', "reflection"),
        ('{"rotation": [[1,0,0],[0,1,0],[0,0,1]], "position": [0,0,"x"]}', "not numeric"),
    ],
)
def test_invalid_target_pose_is_reported(tmp_path, poses, capsys, content, message):
    (tmp_path / "T.json").write_text(content)
    assert _run(tmp_path) == 2
    err = capsys.readouterr().err
    assert message in err and "T.json" in err
    assert not (tmp_path / "X.json").exists()


def test_missing_files_and_bad_output(tmp_path, poses, capsys):
    assert _run(tmp_path, projector="nope.json") == 2
    assert "nope.json: file not found" in capsys.readouterr().err
    assert _run(tmp_path, out="no/such/dir/X.json") == 2
    assert "folder does not exist" in capsys.readouterr().err
    assert _run(tmp_path, out="T.json") == 2
    assert "overwrite an input" in capsys.readouterr().err
    assert json.loads((tmp_path / "T.json").read_text())["position"] == pytest.approx(poses[1].position)


def test_requires_all_options(tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["calibrate", "target", "--projector-pose", str(tmp_path / "P.json")])
    assert info.value.code == 2
    with pytest.raises(SystemExit):
        main(["calibrate"])


def test_output_is_a_pose_file(tmp_path, poses):
    assert _run(tmp_path) == 0
    data = json.loads((tmp_path / "X.json").read_text())
    assert set(data) == {"rotation", "position"}
    Pose(np.array(data["rotation"]), np.array(data["position"]))
