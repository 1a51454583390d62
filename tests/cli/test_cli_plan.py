"""`colorstation plan poses` writes the contract of docs/formats.md, and its score is honest."""

import json
import warnings

import numpy as np
import pytest
from scene_factory import build_scene

from colorstation.cli import main
from colorstation.cli.plan import SEARCH_WIDTH, VERIFY_WIDTH, auto_scale
from colorstation.plan.score import PoseScorer
from colorstation.poses import load_pose
from colorstation.station import Station

REGION = "position_min = [-1.5, -1.5, 0.9]\nposition_max = [1.5, 1.5, 3.0]\naim = [0.0, 0.0, 0.0]\n"
ARGS = ["--initial", "8", "--rounds", "2", "--population", "5", "--quiet"]


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli_plan")
    scene = build_scene(root / "scene", grid=6)
    region = root / "region.toml"
    region.write_text(REGION)
    out = root / "out"
    argv = ["plan", "poses", str(scene), "--projector", "main", "--variant", "sand", "--variant", "vivid"]
    assert main([*argv, "--region", str(region), "--out", str(out), *ARGS]) == 0
    return scene, out


def test_writes_best_pose_and_candidates_best_first(planned):
    _, out = planned
    best = load_pose(out / "best.pose.json")
    lines = [json.loads(line) for line in (out / "candidates.jsonl").read_text().splitlines()]
    assert len(lines) == 8 + 2 * 5 + 1  # the Latin hypercube, the rounds, the scene's own pose
    for line in lines:
        assert {"pose", "score", "lit", "in_gamut"} <= set(line)
        assert set(line["pose"]) == {"rotation", "position"}
        assert 0 <= line["score"] <= line["lit"] <= 1
    scores = [line["score"] for line in lines]
    assert scores == sorted(scores, reverse=True)
    np.testing.assert_allclose(lines[0]["pose"]["position"], best.position, atol=1e-12)
    np.testing.assert_allclose(lines[0]["pose"]["rotation"], best.rotation, atol=1e-9)
    assert lines[0]["scale"] == pytest.approx(0.25) and {line["scale"] for line in lines[1:]} >= {0.1}
    lo, hi = np.array([-1.5, -1.5, 0.9]), np.array([1.5, 1.5, 3.0])
    assert np.all(best.position >= lo) and np.all(best.position <= hi)


def test_default_scales_keep_small_projectors_resolved():
    assert auto_scale(1400, SEARCH_WIDTH) == pytest.approx(0.1)
    assert auto_scale(280, SEARCH_WIDTH) == pytest.approx(0.5)  # not a 28-pixel frame
    assert auto_scale(280, VERIFY_WIDTH) == 1.0


def test_claimed_score_is_the_full_resolution_prediction(planned):
    """What the command promises is what compensate's full-resolution frames show."""
    scene, out = planned
    best = load_pose(out / "best.pose.json")
    claimed = json.loads((out / "candidates.jsonl").read_text().splitlines()[0])
    scorer = PoseScorer(Station(scene), ["main"], ["sand", "vivid"], [0.0, 0.0, 0.0])
    truth = scorer.frame_score(best.position[None], scale=1.0)
    assert claimed["score"] == pytest.approx(truth.score, abs=0.01)
    assert claimed["lit"] == pytest.approx(truth.lit, abs=0.01)


def test_bad_region_and_projector_are_clear_errors(planned, tmp_path, capsys):
    scene, _ = planned
    region = tmp_path / "region.toml"

    def plan_poses(projector):
        argv = ["plan", "poses", str(scene), "--projector", projector, "--variant", "sand"]
        return main([*argv, "--region", str(region), "--out", str(tmp_path / "o")])

    region.write_text(REGION.replace("aim", "aimm"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = plan_poses("main")
    assert code == 2
    err = capsys.readouterr().err
    assert "aim" in err and "region.toml" in err
    region.write_text(REGION)
    assert plan_poses("nope") == 2 and "unknown projector 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
