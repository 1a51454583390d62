"""The split in the Qt-free model: the setting, the pair, pair jobs, and which frame is shown.

Frames here are made by hand (no solve), on a clock the test moves, so each
rule of ``ProjectorState.display_frame`` is checked on its own.
"""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from test_gui_models import FakeStation, Recorder

from colorstation.poses import look_at
from gui.model.jobs import PairJob, SolvedFrame, SolveJob, choose_pair, pair_note
from gui.model.review import StationModel
from gui.model.review_state import SPLIT_LAG_S


class Clock:
    def __init__(self, t: float = 10.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


def made(job: SolveJob) -> SolvedFrame:
    """A hand-made answer to ``job`` (the model never looks into the frame)."""
    return SolvedFrame(job, SimpleNamespace(), None, {}, 0.0, 1.0)


def made_pair(job: PairJob) -> dict[str, SolvedFrame]:
    return {name: made(job.view(name)) for name in job.names}


@pytest.fixture
def model():
    model = StationModel(clock=Clock())
    model.set_station(FakeStation())
    return model


def move(model, name: str, x: float, t: float) -> None:
    model.clock.t = t
    model.set_source(name, "manual")
    model.set_pose(name, look_at((x, -0.2, 1.5), (x, 0, 0)), "manual")


def test_split_is_on_for_the_first_two_projectors_and_toggling_requests_solves(model):
    assert model.split and model.split_pair == ("left", "right")
    left, right = model.projectors["left"], model.projectors["right"]
    assert left.partner is right and right.partner is left
    rec = Recorder(model.events, "split", "request")
    model.set_split(False)
    model.set_split(False)  # unchanged: silent
    assert rec.calls == [("split", False), ("request", "left"), ("request", "right")]
    assert model.split_pair is None and left.partner is None
    assert model.job("left", "split") is None and isinstance(model.job("left", "full"), SolveJob)
    model.set_split(True)
    assert rec.names()[-3:] == ["split", "request", "request"]
    split, full = model.job("left", "split"), model.job("right", "full")
    assert isinstance(split, PairJob) and isinstance(full, PairJob)
    assert split.key == full.key == ("left", "right")  # one job for both: latest wins per pair
    assert (split.scale, full.scale) == (model.preview_scale, 1.0)
    assert split.poses == {"left": left.pose, "right": right.pose}
    assert split.pose_stamps == {"left": left.pose_stamp, "right": right.pose_stamp}
    assert isinstance(model.job("left", "preview"), SolveJob)  # the live overlay stays alone


def test_more_than_two_projectors_split_the_first_two_and_say_so():
    station = FakeStation()
    station.scene.projectors["middle"] = station.scene.projectors["right"]
    model = StationModel()
    model.set_station(station)
    assert model.split_pair == ("left", "right")
    assert "middle solved alone" in model.split_note() and "3 projectors" in model.split_note()
    assert isinstance(model.job("middle", "full"), SolveJob) and model.job("middle", "split") is None
    model.set_split(False)
    assert model.split_note() is None
    assert choose_pair(["only"]) is None and pair_note(["a", "b"]) is None


def test_a_split_frame_is_shown_only_while_both_poses_and_the_settings_are_current(model):
    left = model.projectors["left"]
    preview = made(model.job("left", "preview"))
    assert model.accept_frame(preview)
    assert left.display_frame() is preview and left.split_pending()
    split = made_pair(model.job("left", "split"))
    assert model.accept_frame(split["left"]) and model.accept_frame(split["right"])
    assert left.display_frame() is split["left"] and not left.split_pending()
    full = made_pair(model.job("left", "full"))
    assert model.accept_frame(full["left"])
    assert left.display_frame() is full["left"]  # equally current: full over split over preview
    move(model, "right", 0.12, t=10.0 + SPLIT_LAG_S + 0.5)  # the partner jumps: both split frames are stale
    assert left.display_frame() is preview and left.split_pending()
    newer = made_pair(model.job("right", "split"))
    assert model.accept_frame(newer["left"])
    assert left.display_frame() is newer["left"]  # the split of the new poses beats the stale full
    assert left.overlay_frame() is newer["left"]
    model.set_variant("red")  # other settings: the newest single-projector preview again
    assert left.display_frame() is preview and left.overlay_frame() is preview


def test_accept_frame_keeps_pair_and_single_frames_apart(model):
    pair = model.job("left", "full")
    single = SolveJob(
        model.station,
        "left",
        "full",
        model.variant,
        model.options,
        pair.poses["left"],
        1.0,
        pair.pose_stamps["left"],
        model.clock(),
    )
    assert not model.accept_frame(made(single))  # split on: the pair's full image is the split one
    model.set_split(False)
    assert not model.accept_frame(made(pair.view("left")))  # split off: a late pair frame is dropped
    assert model.accept_frame(made(single))
    model.set_split(True)
    older = made_pair(model.job("left", "split"))
    move(model, "left", 0.0, t=12.0)
    newer = made_pair(model.job("left", "split"))
    assert model.accept_frame(newer["left"]) and not model.accept_frame(older["left"])
    assert model.expects(model.job("left", "split")) and not model.expects(single)


def test_tracking_lost_on_one_projector_freezes_it_and_the_partner_goes_on(model):
    left, right = model.projectors["left"], model.projectors["right"]
    model.set_source("left", "tracking")
    split = made_pair(model.job("left", "split"))
    for frame in split.values():
        model.accept_frame(frame)
    assert left.display_frame() is split["left"]
    model.set_tracking_lost("left", True)
    assert model.job("left", "preview") is None
    move(model, "right", 0.12, t=12.0)
    pair = model.job("right", "split")  # still solved: the frozen projector at its last pose
    assert pair.poses["left"] is left.pose and pair.pose_stamps["left"] == left.pose_stamp
    answer = made_pair(pair)
    assert not model.accept_frame(answer["left"]) and model.accept_frame(answer["right"])
    assert right.display_frame() is answer["right"]
    assert left.display_frame() is split["left"] and left.overlay_frame() is split["left"]  # frozen
    assert not left.split_pending()
    model.set_tracking_lost("left", False)
    assert left.display_frame() is None  # unfrozen: its split is stale (the partner moved), no preview yet
    assert model.accept_frame(answer["left"]) and left.display_frame() is answer["left"]


def test_while_the_pair_moves_the_split_follows_a_reduced_scale_one_included(model):
    from dataclasses import replace

    left = model.projectors["left"]
    assert model.accept_frame(made(model.job("left", "preview")))
    rest = made_pair(model.job("left", "split"))
    assert model.accept_frame(rest["left"])
    move(model, "left", 0.01, t=10.1)  # the next pose of a sweep: the split a tenth of a second behind
    assert left.display_frame() is rest["left"] and left.overlay_frame() is rest["left"]
    assert not left.split_pending() and left.moving_note() == "100 ms behind"
    job = model.job("left", "split")
    reduced = made_pair(replace(job, scale=0.125, reduced_from=job.scale))  # what the split thread solves
    assert model.accept_frame(reduced["left"]) and left.display_frame() is reduced["left"]
    assert left.moving_note() == "moving 0.12×"  # the current poses, coarser
    assert model.job("left", "preview") is None and model.overlay_kind("left") == "split"  # nobody sees a preview
    assert isinstance(model.job("right", "preview"), SolveJob)  # the partner has no split frame yet
    assert model.accept_frame(reduced["right"]) and model.job("right", "preview") is None
    again = made_pair(job)  # the same poses at the preview scale when they rest: it replaces the coarse one
    assert model.accept_frame(again["left"]) and left.display_frame() is again["left"]
    assert not model.accept_frame(reduced["left"])  # and a late coarse one of the same poses does not
    assert left.moving_note() is None and isinstance(model.job("left", "preview"), SolveJob)
    model.set_preview_scale(0.5)  # reduced from another preview scale: not of the current settings
    assert not model.accept_frame(made_pair(replace(job, scale=0.125, reduced_from=0.25))["left"])
    move(model, "left", 0.02, t=10.2 + SPLIT_LAG_S)  # further behind than SPLIT_LAG_S: alone, split pending
    assert left.display_frame() is left.frames["preview"] and left.split_pending()
