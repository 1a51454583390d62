"""The fused in-gamut kernel: the same share as the frames compensate solves, batched, with its numpy reference."""

from pathlib import Path

import numpy as np
import pytest
from scene_factory import build_scene

from colorstation.plan.gamut import KERNEL_AGREEMENT, in_gamut_areas, in_gamut_areas_reference, unsupported
from colorstation.plan.score import PoseScorer
from colorstation.solve.frame import SolveOptions
from colorstation.solve.pixels import scaled_intrinsics
from colorstation.station import Station

VARIANTS = ["sand", "vivid"]
PANEL_POSES = [(0.0, 0.0, 3.2), (0.3, -0.2, 1.4), (-0.8, 0.5, 2.2), (0.0, 0.0, 1.0), (2.6, 0.4, 0.6)]
"""Whole panel, partly in view, off-axis, a close-up and a grazing view (cos θ near the floor)."""
DEMO = Path(__file__).resolve().parents[2] / "measurements" / "demo" / "scene.toml"


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    return Station(build_scene(tmp_path_factory.mktemp("plan_gamut"), grid=6))


@pytest.fixture(scope="module")
def scorer(station):
    return PoseScorer(station, ["main"], VARIANTS, [0.0, 0.0, 0.0], scale=0.1)


def assert_same_score(kernel, frames):
    assert kernel.lit == pytest.approx(frames.lit, abs=KERNEL_AGREEMENT)
    for variant, share in frames.per_variant.items():
        assert kernel.per_variant[variant] == pytest.approx(share, abs=KERNEL_AGREEMENT), variant
    assert kernel.score == pytest.approx(frames.score, abs=KERNEL_AGREEMENT)


@pytest.mark.parametrize("scale", [0.1, 0.25])
def test_kernel_scores_what_the_frames_show_on_the_panel(scorer, scale):
    assert scorer.gamut is not None and scorer.frames_reason is None
    kernel = scorer.score_many([np.array([p]) for p in PANEL_POSES], scale=scale)
    shares = []
    for position, result in zip(PANEL_POSES, kernel):
        frames = scorer.frame_score(np.array([position]), scale=scale)
        assert_same_score(result, frames)
        shares.append(frames.score)
    assert max(shares) - min(shares) > 0.3  # the poses differ: the agreement is not that of empty frames


def test_one_call_for_many_poses_scores_each_as_alone(scorer):
    batch = scorer.score_many([np.array([p]) for p in PANEL_POSES])
    for position, result in zip(PANEL_POSES, batch):
        alone = scorer.score(np.array([position]))
        assert result.score == pytest.approx(alone.score, abs=1e-12)
        assert result.poses["main"].position == pytest.approx(alone.poses["main"].position)


def test_kernel_matches_its_numpy_reference(scorer, station):
    """The fused kernel against Möller–Trumbore rays, lut.transport's eq. 15–16 and invert's found flags."""
    intr = scaled_intrinsics(station.scene.projectors["main"].intrinsics, 0.05)
    poses = [scorer.pose(p) for p in PANEL_POSES[:3]]
    args = (scorer.gamut, np.stack([p.rotation for p in poses]), np.stack([p.position for p in poses]), intr)
    lit, shown = in_gamut_areas(*args)
    lit_ref, shown_ref = in_gamut_areas_reference(*args)
    area = scorer.total_area
    np.testing.assert_allclose(lit / area, lit_ref / area, atol=KERNEL_AGREEMENT)
    np.testing.assert_allclose(shown / area, shown_ref / area, atol=KERNEL_AGREEMENT)
    assert np.all(shown <= lit[:, None] * (1 + 1e-12)) and shown.max() > 0


def test_the_demo_door_scores_as_its_frames():
    """The brief's check: on the demo door the kernel's share is the full solve's within 0.01 (here: equal)."""
    station = Station(str(DEMO))
    scorer = PoseScorer(station, ["main"], ["sand", "graphite", "red"], [0.0, 0.0, 0.58], scale=0.1)
    rng = np.random.default_rng(3)
    positions = np.array([-1.6, -2.6, 0.2]) + rng.random((4, 3)) * np.array([3.2, 1.6, 1.2])
    for position, result in zip(positions, scorer.score_many([p[None] for p in positions])):
        assert_same_score(result, scorer.frame_score(position[None]))
    assert KERNEL_AGREEMENT <= 0.01


def test_frames_are_solved_where_the_kernel_cannot_stand_for_them(station, scorer):
    auto = SolveOptions(lightness_offset="auto")
    assert "auto" in unsupported(station, ["main"], auto)
    assert "matrix" in unsupported(station, ["main"], SolveOptions(method="matrix"))
    assert "two projectors" in unsupported(station, ["main", "main"], SolveOptions())
    scorer = PoseScorer(station, ["main"], VARIANTS, [0.0, 0.0, 0.0], auto, scale=0.1)
    assert scorer.gamut is None and scorer.batch == 1 and "auto" in scorer.frames_reason
    asked = PoseScorer(station, ["main"], VARIANTS, [0.0, 0.0, 0.0], scale=0.1, kernel=False)
    assert asked.gamut is None
    assert asked.batch == 1 and asked.frames_reason
    assert_same_score(scorer.score(np.array([PANEL_POSES[1]])), asked.score(np.array([PANEL_POSES[1]])))
