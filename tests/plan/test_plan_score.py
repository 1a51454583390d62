"""Pose scores: the station's own frames, area-weighted, unbiased at preview resolution."""

import numpy as np
import pytest
from scene_factory import build_scene

from colorstation.geometry.camera import project_points
from colorstation.plan.score import PoseScorer, mesh_area
from colorstation.solve.frame import MASK_IN_GAMUT
from colorstation.station import Station

VARIANTS = ["sand", "vivid"]
AIM = [0.0, 0.0, 0.0]


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    return Station(build_scene(tmp_path_factory.mktemp("plan_score"), grid=6))


@pytest.fixture(scope="module")
def scorer(station):
    return PoseScorer(station, ["main"], VARIANTS, AIM, scale=0.1)


def test_mesh_area_of_the_panel(station):
    assert mesh_area(station.scene.mesh) == pytest.approx(4.0, rel=1e-9)  # the 2 m × 2 m panel


@pytest.mark.parametrize("position", [(0.0, 0.0, 3.2), (1.0, 0.3, 3.3)])
def test_whole_panel_in_view_is_all_lit(scorer, position):
    """Seen whole, head-on or 17° off the normal, the pixel areas add up to the panel's area."""
    result = scorer.score(np.array([position]))
    assert result.lit == pytest.approx(1.0, abs=0.01)


def test_half_the_panel_in_view(scorer):
    """Close in, the pixels' areas add up to the frustum's footprint on the plane."""
    intr = scorer.station.scene.projectors["main"].intrinsics
    d = 1.0
    footprint = (intr.width / intr.fx * d) * (intr.height / intr.fy * d)  # head-on: w·d/f × h·d/f
    result = scorer.score(np.array([[0.0, 0.0, d]]))
    assert result.lit == pytest.approx(footprint / 4.0, rel=0.02)


def face_truth(station, pose, variant):
    """Independent count by mesh faces: a face is lit when its centre's full-resolution pixel
    hits that face, and shows the colour when that pixel is in gamut; weighted by face area."""
    mesh = station.scene.mesh
    geometry = station.geometry("main", pose)
    frame = station.solve("main", variant, geometry=geometry)
    V = mesh.vertices[mesh.faces]
    area = 0.5 * np.linalg.norm(np.cross(V[:, 1] - V[:, 0], V[:, 2] - V[:, 0]), axis=1)
    intr = station.scene.projectors["main"].intrinsics
    uv, depth = project_points(intr, pose, V.mean(axis=1))
    u, v = np.round(uv[:, 0]).astype(int), np.round(uv[:, 1]).astype(int)
    inside = (depth > 0) & (u >= 0) & (u < intr.width) & (v >= 0) & (v < intr.height)
    pixel = np.where(inside, v * intr.width + u, 0)
    row = np.full(intr.width * intr.height, -1)
    row[geometry.index] = np.arange(geometry.index.size)
    hit = inside & (row[pixel] >= 0)
    lit = hit & (np.linalg.norm(geometry.point[row[pixel]] - V.mean(axis=1), axis=1) < 0.05)
    shown = lit & (frame.mask.reshape(-1)[pixel] == MASK_IN_GAMUT)
    return area[lit].sum() / area.sum(), area[shown].sum() / area.sum()


@pytest.mark.parametrize("position", [(0.3, -0.2, 1.4), (-0.8, 0.5, 2.2)])
def test_preview_score_matches_a_face_count_at_full_resolution(scorer, station, position):
    """The 0.1-scale score (what the search ranks by) agrees with an independent
    face-area count on the full-resolution frames that compensate would write."""
    result = scorer.score(np.array([position]))
    truths = [face_truth(station, result.poses["main"], v) for v in VARIANTS]
    assert result.lit == pytest.approx(truths[0][0], abs=0.02)
    assert result.score == pytest.approx(np.mean([t[1] for t in truths]), abs=0.02)
    assert 0.0 < result.score < 1.0  # the pose matters: neither nothing nor everything is shown
    full = scorer.score(np.array([position]), scale=1.0)
    assert result.score == pytest.approx(full.score, abs=0.01)
    assert result.in_gamut == pytest.approx(result.score / result.lit, rel=1e-9)


def test_pose_looks_at_the_aim_without_roll(scorer):
    pose = scorer.pose([1.0, 0.5, 2.0])
    view = np.asarray(AIM) - pose.position
    np.testing.assert_allclose(pose.rotation[:, 2], view / np.linalg.norm(view), atol=1e-12)
    assert abs(pose.rotation[:, 0] @ scorer.up) < 1e-12  # x axis level: no roll
