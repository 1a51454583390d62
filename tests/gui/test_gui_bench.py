"""The overlay benchmark runs end to end (on the fake station; figures are not checked)."""

from __future__ import annotations

import numpy as np
import pytest
from test_gui_models import FakeStation, fake_split

from gui.bench import demo_trajectory, format_report, format_still, run_benchmark, run_still


def test_demo_trajectory_sweeps_around_the_scene_pose_aimed_at_its_target():
    scene = FakeStation().scene
    samples = demo_trajectory(scene, "left", seconds=4.0, rate=60.0)
    assert len(samples) == 240 and samples[1].t == pytest.approx(1 / 60)
    base = scene.projectors["left"].pose
    offsets = np.array([s.pose.position - base.position for s in samples])
    assert np.allclose(offsets[0], 0) and np.abs(offsets).max() == pytest.approx(0.10, abs=1e-3)
    depth = (scene.mesh.vertices.mean(axis=0) - base.position) @ base.rotation[:, 2]
    target = base.position + base.rotation[:, 2] * depth  # on the axis, level with the mesh centre
    for s in samples[::40]:  # the optical axis keeps passing through the target point
        axis = s.pose.rotation[:, 2]
        to_target = target - s.pose.position
        assert np.allclose(np.cross(axis, to_target / np.linalg.norm(to_target)), 0, atol=1e-9)


@pytest.mark.parametrize("window", [False, True])
def test_benchmark_reports_overlay_rate_and_latency(qapp, window):
    report = run_benchmark(FakeStation(delay=0.01), seconds=0.6, warm_up_s=0.2, window=window, split_solver=fake_split)
    preview = report["preview"]
    assert report["errors"] == [] and report["mode"] == ("window" if window else "headless")
    assert preview["frames"] > 3 and preview["fps"] > 5
    assert 0 < preview["latency_ms"]["mean"] < 500
    assert report["preview_size"] == [20, 15]  # 80 × 60 at the default preview scale 0.25
    assert "pose→image latency" in format_report(report)
    split = report["split"]  # the pair's split of the moving projector, counted like the preview
    assert split["frames"] >= split["moving_frames"] >= 0 and report["split_jobs"]["completed"] >= 1
    rest = report["rest_ms"]  # after the motion: the last pose's split, then its full-resolution split
    assert set(rest) == {"split", "full"} and 0 < rest["split"] <= rest["full"]
    assert "at rest, from the last pose to full quality: split" in format_report(report)


def test_still_times_the_first_frame_of_every_kind_split_or_not(qapp):
    report = run_still(FakeStation(), split_solver=fake_split, timeout_s=5.0)
    kinds = report["kinds"]
    assert report["errors"] == [] and report["split_pair"] == ("left", "right")
    assert set(kinds) == {"preview", "split", "full"}
    assert kinds["split"]["size"] == [20, 15] and kinds["full"]["size"] == [80, 60]
    assert set(kinds["full"]["overlap_pixels"]) == {"left", "right"} and kinds["preview"]["overlap_pixels"] == {}
    assert "split 20×15: solve" in format_still(report)
    alone = run_still(FakeStation(), split=False, timeout_s=5.0)
    assert set(alone["kinds"]) == {"preview", "full"} and alone["split_pair"] is None
