"""Two projectors planned together: the area either lights, the overlap once, the split's colour."""

import numpy as np
import pytest
from two_projector_factory import build_two_projector_scene, led_and_lamp

from colorstation.plan.region import Region
from colorstation.plan.score import PoseScorer
from colorstation.plan.search import SearchSettings, plan_poses
from colorstation.station import Station

VARIANTS = {"vivid": {"clay": "lab = [55.0, 75.0, 30.0]", "primer": "lab = [60.0, -60.0, -20.0]"}}
LEFT, RIGHT = np.array([-0.9, -0.3, 1.6]), np.array([0.9, -0.3, 1.6])


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    return Station(
        build_two_projector_scene(tmp_path_factory.mktemp("plan_pair"), VARIANTS, models=led_and_lamp(), scale=0.2)
    )


def scorers(station, scale=0.5):
    make = lambda names: PoseScorer(station, names, ["vivid"], [0.0, 0.0, 0.0], scale=scale)  # noqa: E731
    return make(["a", "b"]), make(["a"]), make(["b"])


def test_the_same_pose_twice_lights_no_more(station):
    pair, alone, _ = scorers(station)
    both = pair.score(np.array([LEFT, LEFT]))
    one = alone.score(LEFT[None])
    assert both.lit == pytest.approx(one.lit, abs=0.01)  # the overlap is counted once
    assert both.score >= one.score - 0.01


def test_a_pair_apart_counts_either_and_the_split(station):
    pair, a, b = scorers(station)
    both = pair.score(np.array([LEFT, RIGHT]))
    alone_a, alone_b = a.score(LEFT[None]), b.score(RIGHT[None])
    assert max(alone_a.lit, alone_b.lit) + 0.02 < both.lit < alone_a.lit + alone_b.lit - 0.02
    assert both.score > max(alone_a.score, alone_b.score) + 0.02
    assert set(both.poses) == {"a", "b"}
    line = both.to_json()
    assert set(line["poses"]) == {"a", "b"} and line["pose"] == line["poses"]["a"]


def test_the_pair_search_moves_both(station):
    """Where the search goes, not how finely it scores: 70 × 52 frames."""
    pair, _, _ = scorers(station, scale=0.25)
    lo, hi = np.array([-1.2, -0.8, 1.2]), np.array([1.2, 0.8, 2.0])
    results = plan_poses(
        pair, Region(lo, hi, np.zeros(3)), SearchSettings(initial=6, rounds=1, population=3, verify_scale=0.25)
    )
    assert len(results) == 9
    for r in results:
        for pose in r.poses.values():
            assert np.all(pose.position >= lo - 1e-9) and np.all(pose.position <= hi + 1e-9)
    assert results[0].score == max(r.score for r in results)
