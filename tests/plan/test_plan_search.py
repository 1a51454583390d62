"""The pose search beats random poses and keeps to the region's constraints."""

import numpy as np
import pytest
from scene_factory import build_scene

from colorstation.errors import ColorstationError
from colorstation.plan.region import Region
from colorstation.plan.score import PoseScorer
from colorstation.plan.search import SearchSettings, plan_poses
from colorstation.station import Station

LO, HI = np.array([-1.5, -1.5, 0.9]), np.array([1.5, 1.5, 3.0])


@pytest.fixture(scope="module")
def scorer(tmp_path_factory):
    station = Station(build_scene(tmp_path_factory.mktemp("plan_search"), grid=6))
    return PoseScorer(station, ["main"], ["sand", "vivid"], [0.0, 0.0, 0.0], scale=0.1)


def test_search_beats_the_best_of_random_poses(scorer):
    rng = np.random.default_rng(7)
    random_best = max(scorer.score((LO + rng.random(3) * (HI - LO))[None]).score for _ in range(16))
    region = Region(LO, HI, np.zeros(3))
    results = plan_poses(scorer, region, SearchSettings(initial=10, rounds=3, population=6, verify_scale=0.1))
    assert len(results) == 10 + 3 * 6
    scores = [r.score for r in results]
    assert scores == sorted(scores, reverse=True)
    assert results[0].score >= random_best - 0.005


def test_constraints_are_kept(scorer):
    avoid = ((np.array([-1.5, -1.5, 0.9]), np.array([0.0, 1.5, 3.0])),)  # the whole x < 0 half
    region = Region(LO, HI, np.zeros(3), min_distance=1.5, min_lit=0.3, avoid=avoid)
    results = plan_poses(scorer, region, SearchSettings(initial=6, rounds=1, population=4, verify_scale=0.1))
    positions = np.array([r.poses["main"].position for r in results])
    assert np.all(positions[:, 0] > 0)
    assert np.all(scorer.distance_to_object(positions) >= 1.5)
    assert np.all(positions >= LO - 1e-9) and np.all(positions <= HI + 1e-9)
    meets = [r.lit >= 0.3 for r in results]
    assert meets == sorted(meets, reverse=True)  # poses lighting too little come last


def test_no_allowed_position_is_an_error(scorer):
    region = Region(LO, HI, np.zeros(3), avoid=((LO - 1, HI + 1),), source="region.toml")
    with pytest.raises(ColorstationError, match="no allowed projector position") as info:
        plan_poses(scorer, region, SearchSettings(initial=4, rounds=0))
    assert info.value.file == "region.toml"


@pytest.mark.parametrize("kernel", [True, False])
def test_a_cancelled_search_returns_what_it_scored(scorer, kernel):
    """Cancel is asked between batches: the kernel's (scorer.batch poses a call) or single frames."""
    scorer = PoseScorer(scorer.station, ["main"], ["sand", "vivid"], [0.0, 0.0, 0.0], scale=0.1, kernel=kernel)
    before = scorer.evaluations
    stop = lambda: scorer.evaluations - before >= 3  # noqa: E731
    results = plan_poses(scorer, Region(LO, HI, np.zeros(3)), SearchSettings(initial=10, rounds=3), cancelled=stop)
    stopped = scorer.evaluations - before
    assert len(results) == stopped  # nothing verified once cancelled
    assert 3 <= stopped <= min(10, 3 + scorer.batch - 1)  # the batch under way is finished, no round starts
    assert stopped == 3 or kernel
    assert [r.score for r in results] == sorted((r.score for r in results), reverse=True)
