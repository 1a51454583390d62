"""The split's pacing rules (gui.model.pacing), on hand-made pair jobs and durations (Qt-free)."""

from __future__ import annotations

import pytest
from test_gui_models import FakeStation

from gui.model.pacing import SplitPacer
from gui.model.review import StationModel


@pytest.fixture
def model():
    model = StationModel(clock=lambda: model.t)
    model.t = 10.0
    model.set_station(FakeStation())
    model.set_source("left", "manual")
    return model


def at(model, t: float, x: float = 0.0):
    """The pair's split job after ``left`` got a pose at pose time ``t``."""
    from colorstation.poses import look_at

    model.t = t
    model.set_pose("left", look_at((x, -0.2, 1.5), (x, 0, 0)), "manual")
    return model.job("left", "split")


def test_a_job_is_moving_when_its_poses_changed_within_the_rest_time(model):
    pacer = SplitPacer(rest_s=0.15)
    assert not pacer.note(at(model, 10.0))  # the first: nothing to compare with
    assert pacer.note(at(model, 10.0 + 1 / 60, 0.01))  # the next pose of a 60 Hz stream
    assert pacer.note(at(model, 10.0 + 2 / 60, 0.02))
    assert not pacer.note(model.job("left", "split"))  # same poses (a variant, an option): at rest
    assert not pacer.note(at(model, 11.0, 0.03))  # a pose after a pause
    assert pacer.note(at(model, 11.1, 0.04))


def test_expected_time_is_the_moving_average_else_scaled_by_pixels():
    pacer = SplitPacer()
    assert pacer.expected(0.25) is None
    pacer.record(0.25, 1.0)
    assert pacer.expected(0.25) == 1.0 and pacer.expected(0.125) == pytest.approx(0.25)
    pacer.record(0.25, 2.0)
    assert pacer.expected(0.25) == pytest.approx(1.3)  # 0.3 of the newest
    assert pacer.scales(0.25) == pytest.approx([0.25, 0.2, 0.16, 0.128, 0.1024, 0.08192, 0.065536])
    assert min(SplitPacer(min_scale=0.1).scales(0.25)) >= 0.1


def test_the_moving_scale_keeps_up_steps_down_on_a_miss_and_up_with_room():
    assert SplitPacer().moving_scale(0.25) == pytest.approx(0.065536)  # nothing measured: coarse first
    assert SplitPacer(moving_scales=False).moving_scale(0.25) == 0.25
    pacer = SplitPacer(moving_fps=10.0)  # 100 ms a frame
    pacer.record(0.25, 0.4)  # the split at rest: 4 frames
    assert pacer.moving_scale(0.25) == pytest.approx(0.1024)  # 0.4 s × (0.1024 / 0.25)² = 67 ms
    steps = []
    for seconds in (0.15, 0.14, 0.139, 0.14, 0.15, 0.15):  # fixed costs: the smaller scales are no faster
        pacer.record(pacer.moving_scale(0.25), seconds)
        steps.append(pacer.moving_scale(0.25))
    # down while the smaller scale is unmeasured, back up once it is known to be no faster, then it stays
    assert steps == pytest.approx([0.08192, 0.065536, 0.08192, 0.1024, 0.1024, 0.1024])
    for _ in range(8):  # the machine got quiet: the rest splits say so too
        pacer.record(0.25, 0.03)
    for _ in range(12):
        pacer.record(pacer.moving_scale(0.25), 0.03)
    assert pacer.moving_scale(0.25) == 0.25  # one step up at a time, while the larger one fits with margin


def test_cancel_only_when_that_brings_a_frame_sooner(model):
    pacer = SplitPacer(moving_fps=10.0)
    rest = model.job("left", "split")
    assert pacer.cancels(rest, 0.0, newer_moving=True)  # nothing measured: a moving split is coarser, sooner
    assert pacer.cancels(rest, 0.0, newer_moving=False)  # a change at rest cancels, as before
    coarse = pacer.solving(rest, moving=True)
    assert not pacer.cancels(coarse, 0.0, newer_moving=True)  # the moving scale itself finishes: no starving
    pacer.record(0.25, 1.0)
    assert pacer.cancels(rest, 0.1, newer_moving=False)
    assert not pacer.cancels(rest, 0.6, newer_moving=False)  # past half its time: it finishes
    assert pacer.cancels(rest, 0.1, newer_moving=True)  # the moving split is out long before it
    moving = pacer.solving(rest, moving=True)
    assert moving.moving and moving.scale < 0.25 and moving.reduced_from == 0.25
    assert moving.key == rest.key and pacer.solving(rest, moving=False) is rest
    pacer.record(moving.scale, 0.08)
    assert not pacer.cancels(moving, 0.0, newer_moving=True)  # same scale: the newest pose waits instead
    back = pacer.at_rest(moving)
    assert back.scale == 0.25 and not back.moving and back.poses is moving.poses
    full = SplitPacer.for_kind("full")
    assert full.wait_for_rest and not full.moving_scales
    assert full.cancels(model.job("left", "full"), 0.0, newer_moving=True)  # at full resolution: stale, cancel


def test_a_moving_split_skips_the_other_methods_repair(model):
    """The moving split asks the engine for its own method only (compare=False); at rest, both."""
    from test_gui_models import fake_split

    from gui.model.jobs import solve_pair

    asked = []

    def recording_split(*args, compare=True, **kwargs):
        asked.append(compare)
        return fake_split(*args, compare=compare, **kwargs)

    job = at(model, 10.0)
    moving = SplitPacer().solving(job, moving=True)
    assert moving.moving and not job.moving
    for pair in (moving, job):
        frames = solve_pair(pair, {}, recording_split)
        assert (frames[0].stats["overlap"]["greedy_solved"] is None) == pair.moving
    assert asked == [False, True]
