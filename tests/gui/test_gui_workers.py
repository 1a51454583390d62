"""Solve and load workers: latest wins, failures reported, threads joined."""

from __future__ import annotations

import threading
import time

import pytest
from PyQt6.QtCore import QTimer
from test_gui_models import FakeStation, fake_split

from colorstation.errors import ColorstationError, SolveCancelled
from colorstation.poses import look_at
from colorstation.solve.frame import MASK_OVERLAP, SolveOptions
from gui.model.jobs import solve_job
from gui.model.review import StationModel
from gui.workers import SceneLoader, SolveThread, connect_workers


@pytest.fixture
def worker(qtbot):
    thread = SolveThread("preview")
    thread.start()
    yield thread
    thread.stop()
    assert not thread.isRunning()


def _jobs(model, xs, name="left"):
    model.set_source(name, "manual")
    jobs = []
    for x in xs:
        model.set_pose(name, look_at((x, -0.2, 1.5), (x, 0, 0)), "manual")
        jobs.append(model.job(name, "preview"))
    return jobs


def test_latest_wins_when_jobs_come_faster_than_solves(qtbot, worker):
    station = FakeStation(delay=0.05)
    model = StationModel()
    model.set_station(station)
    results = []
    worker.solved.connect(results.append)
    jobs = _jobs(model, [0.01 * i for i in range(30)])
    for job in jobs:
        worker.submit(job)
    qtbot.waitUntil(lambda: bool(results) and results[-1].job is jobs[-1], timeout=3000)
    assert worker.pending() == 0
    assert len(results) <= 4  # the first, perhaps one in flight, and the newest
    assert worker.superseded >= len(jobs) - 4
    assert worker.completed == len(results)
    assert [r.job.pose.position[0] for r in results] == sorted(r.job.pose.position[0] for r in results)


def test_projectors_take_turns_and_geometry_is_reused(qtbot, worker):
    station = FakeStation()
    model = StationModel()
    model.set_station(station)
    results = []
    worker.solved.connect(results.append)
    worker.submit(model.job("left", "preview"))
    worker.submit(model.job("right", "preview"))
    qtbot.waitUntil(lambda: len(results) == 2, timeout=3000)
    assert {r.job.projector for r in results} == {"left", "right"}
    cache = {}
    first = solve_job(model.job("left", "preview"), cache)
    model.set_options(out_of_gamut="clip")
    second = solve_job(model.job("left", "preview"), cache)
    assert second.geometry is first.geometry  # same pose: no new ray cast
    assert second.stats["in_gamut_fraction"] == pytest.approx(first.stats["in_gamut_fraction"])


def test_pair_jobs_latest_wins_per_pair_and_answer_per_projector(qtbot):
    thread = SolveThread("split", split_solver=fake_split)
    thread.start()
    station = FakeStation(delay=0.03)
    model = StationModel()
    model.set_station(station)
    results = []
    thread.solved.connect(results.append)
    model.set_source("left", "manual")
    jobs = []
    for x in [0.0025 * i for i in range(20)]:
        model.set_pose("left", look_at((x, -0.2, 1.5), (x, 0, 0)), "manual")
        jobs.append(model.job("right", "split"))  # asked for either projector: the pair's job
    for job in jobs:  # submitted in a burst: faster than a solve on any machine
        thread.submit(job)
    try:  # the newest poses at the preview scale (a loaded machine may first solve them at a moving scale)
        qtbot.waitUntil(
            lambda: (
                len(results) >= 2
                and results[-1].job.pose_stamp == jobs[-1].pose_stamps["right"]
                and results[-2].job.pose_stamp == jobs[-1].pose_stamps["left"]
                and not results[-1].job.moving
            ),
            timeout=3000,
        )
    finally:
        thread.stop()
    assert thread.superseded >= len(jobs) - 3 and len(station.pairs) <= 3 + thread.rested
    assert len(results) == 2 * thread.completed  # one SolvedFrame per projector per pair job
    left, right = results[-2:]
    assert (left.job.projector, right.job.projector) == ("left", "right")
    assert left.job.pair == right.job.pair == ("left", "right") and left.job.kind == "split"
    assert left.job.partner_stamp == right.job.pose_stamp and left.job.pose.position[0] == pytest.approx(0.0475)
    assert left.geometry.width == left.frame.mask.shape[1] == 20  # the geometry the split was solved on
    assert (left.frame.mask == MASK_OVERLAP).any() and left.stats["overlap"]["partner"] == "right"


def test_a_newer_pair_job_cancels_the_running_split(qtbot):
    started, stopped = threading.Event(), threading.Event()

    def slow_split(station, names, *args, cancelled=None, **kwargs):
        if not started.is_set():  # the first solve runs until it is told to stop
            started.set()
            deadline = time.monotonic() + 60
            while not cancelled() and time.monotonic() < deadline:
                time.sleep(0.005)
            stopped.set()
            raise SolveCancelled("cancelled")
        return fake_split(station, names, *args, cancelled=cancelled, **kwargs)

    thread = SolveThread("full", split_solver=slow_split)
    thread.start()
    model = StationModel()
    model.set_station(FakeStation())
    results, failures = [], []
    thread.solved.connect(results.append)
    thread.failed.connect(lambda job, message: failures.append(message))
    thread.submit(model.job("left", "full"))
    assert started.wait(30)
    model.set_source("left", "manual")
    model.set_pose("left", look_at((0.05, -0.2, 1.5), (0.05, 0, 0)), "manual")
    newest = model.job("left", "full")
    thread.submit(newest)
    try:
        qtbot.waitUntil(lambda: len(results) == 2, timeout=30000)
    finally:
        thread.stop()
    assert stopped.is_set() and thread.cancelled == 1 and not failures  # cancelled, not an error
    assert results[0].job.pose_stamp == newest.pose_stamps["left"]


def test_a_split_nearly_done_is_not_cancelled_by_a_newer_pose(qtbot):
    started, release = threading.Event(), threading.Event()
    seen_cancel = []

    def gated_split(station, names, *args, cancelled=None, **kwargs):
        if not started.is_set():  # the first solve runs until the test releases it
            started.set()
            deadline = time.monotonic() + 60
            while not release.is_set() and time.monotonic() < deadline:
                if cancelled():
                    seen_cancel.append(True)
                    raise SolveCancelled("cancelled")
                time.sleep(0.005)
        return fake_split(station, names, *args, cancelled=cancelled, **kwargs)

    model = StationModel()
    model.set_station(FakeStation())
    model.set_source("left", "manual")
    thread = SolveThread("split", split_solver=gated_split)
    thread.pacer.record(model.preview_scale, 0.2)  # splits at the preview scale take 0.2 s
    results = []
    thread.solved.connect(results.append)
    thread.start()
    first = model.job("left", "split")
    thread.submit(first)
    try:
        assert started.wait(60)
        time.sleep(0.15)  # past half its expected 0.2 s (a loaded machine only makes it later)
        for i in range(1, 6):  # poses keep coming: none cancels it
            model.set_pose("left", look_at((0.01 * i, -0.2, 1.5), (0.01 * i, 0, 0)), "manual")
            newest = model.job("left", "split")
            thread.submit(newest)
        release.set()
        qtbot.waitUntil(lambda: any(r.job.pose_stamp == newest.pose_stamps["left"] for r in results), timeout=30_000)
    finally:
        thread.stop()
    assert not seen_cancel and thread.cancelled == 0
    assert results[0].job.pose_stamp == first.pose_stamps["left"]  # the first split's frame came
    assert thread.superseded == 4  # the waiting ones replaced each other: latest wins


def test_a_split_just_started_with_long_to_go_is_cancelled_by_a_newer_pose(qtbot):
    started, stopped = threading.Event(), threading.Event()

    def slow_split(station, names, *args, cancelled=None, **kwargs):
        if not started.is_set():
            started.set()
            deadline = time.monotonic() + 60
            while not cancelled() and time.monotonic() < deadline:
                time.sleep(0.005)
            stopped.set()
            raise SolveCancelled("cancelled")
        return fake_split(station, names, *args, cancelled=cancelled, **kwargs)

    model = StationModel()
    model.set_station(FakeStation())
    model.set_source("left", "manual")
    thread = SolveThread("split", split_solver=slow_split)
    thread.pacer.record(model.preview_scale, 120.0)  # expected two minutes: a newer pose comes far sooner
    results = []
    thread.solved.connect(results.append)
    thread.start()
    thread.submit(model.job("left", "split"))
    try:
        assert started.wait(60)
        model.set_pose("left", look_at((0.05, -0.2, 1.5), (0.05, 0, 0)), "manual")
        newest = model.job("left", "split")
        thread.submit(newest)
        qtbot.waitUntil(lambda: any(r.job.pose_stamp == newest.pose_stamps["left"] for r in results), timeout=30_000)
    finally:
        thread.stop()
    assert stopped.is_set() and thread.cancelled == 1


def scaled_split(seconds_at_quarter: float):
    """A fake split that takes ``seconds_at_quarter`` at scale 0.25, in proportion to the pixels
    (scale²) elsewhere but at most 0.5 s (the full resolution), stopping when cancelled; records
    the scales it solved."""
    scales = []

    def split(station, names, variant, options=SolveOptions(), poses=None, *, scale=1.0, **kwargs):
        scales.append(scale)
        deadline = time.monotonic() + min(seconds_at_quarter * (scale / 0.25) ** 2, 0.5)
        while time.monotonic() < deadline:
            if kwargs.get("cancelled") is not None and kwargs["cancelled"]():
                raise SolveCancelled("cancelled")
            time.sleep(0.002)
        return fake_split(station, names, variant, options, poses, scale=scale, **kwargs)

    split.scales = scales
    return split


def test_split_frames_keep_coming_while_poses_stream_and_the_full_quality_follows_at_rest(qtbot):
    split = scaled_split(1.0)  # 1 s at the preview scale, ≥ 69 ms at any moving scale: 4 poses of a 60 Hz stream
    model = StationModel()
    workers = {kind: SolveThread(kind, split_solver=split) for kind in ("split", "full")}
    connect_workers(model, workers)
    frames = []
    model.events.frame.connect(lambda name, kind: frames.append(model.projectors[name].frames[kind]))
    for worker in workers.values():
        worker.start()
    model.set_station(FakeStation())
    left = model.projectors["left"]
    poses = QTimer(interval=16)  # 60 Hz, on the event loop as the app's pose feeds
    x = iter(range(1, 100_000))
    poses.timeout.connect(lambda: model.set_pose("left", look_at((next(x) * 1e-4, -0.2, 1.5), (0, 0, 0)), "manual"))

    def moving_split_frames():
        return [f for f in frames if f.job.projector == "left" and f.job.kind == "split" and f.job.moving]

    try:
        qtbot.waitUntil(lambda: left.split_frame("full") is not None, timeout=60_000)  # at rest first
        model.set_source("left", "manual")
        poses.start()
        qtbot.waitUntil(lambda: len(moving_split_frames()) >= 5, timeout=60_000)
        moving = moving_split_frames()
        stamps = [f.job.pose_stamp for f in moving]
        assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)  # each a newer pose
        assert all(f.job.scale < model.preview_scale and f.job.reduced_from == model.preview_scale for f in moving)
        assert left.following_split() is not None  # the view shows the split, not the projector alone
        assert workers["split"].superseded > 0  # poses came faster than splits were solved: the newest waited
        poses.stop()  # the pose rests: the preview-scale split, then the full-resolution one, of the last pose
        qtbot.waitUntil(lambda: left.split_frame("full") is not None, timeout=60_000)
    finally:
        poses.stop()
        for worker in workers.values():
            worker.stop()
    rest = left.split_frame("split")
    assert rest is not None and not rest.job.moving and rest.job.scale == model.preview_scale
    assert left.display_frame() is left.frames["full"] and left.moving_note() is None
    last = [f for f in frames if f.job.projector == "left" and f.job.pose_stamp == left.pose_stamp]
    assert [f.job.kind for f in last][-2:] == ["split", "full"]  # the full-resolution split came after


def test_stopping_cancels_a_running_split(qtbot):
    started = threading.Event()

    def endless_split(station, names, *args, cancelled=None, **kwargs):
        started.set()
        deadline = time.monotonic() + 10
        while not cancelled() and time.monotonic() < deadline:
            time.sleep(0.005)
        raise SolveCancelled("cancelled")

    thread = SolveThread("full", split_solver=endless_split)
    thread.start()
    model = StationModel()
    model.set_station(FakeStation())
    thread.submit(model.job("left", "full"))
    assert started.wait(60)  # returns as soon as the split runs; generous for a loaded machine
    t0 = time.monotonic()
    thread.stop()
    assert not thread.isRunning() and time.monotonic() - t0 < 5  # far below the split's 10 s


def test_small_jobs_run_their_kernels_on_one_numba_thread(qtbot):
    import numba

    seen = {}

    def counting_split(station, names, *args, scale=1.0, **kwargs):
        seen[scale] = numba.get_num_threads()  # what this thread's parallel kernels would use
        return fake_split(station, names, *args, scale=scale, **kwargs)

    model = StationModel()
    model.set_station(FakeStation())
    threads = [SolveThread(kind, split_solver=counting_split) for kind in ("split", "full")]
    results = []
    for thread, kind in zip(threads, ("split", "full")):
        thread.solved.connect(results.append)
        thread.start()
        thread.submit(model.job("left", kind))
    try:
        qtbot.waitUntil(lambda: len(results) == 4, timeout=30_000)
    finally:
        for thread in threads:
            thread.stop()
    assert seen == {model.preview_scale: 1, 1.0: numba.get_num_threads()}  # the full resolution: all of them


def test_toggling_the_split_drops_waiting_jobs_that_no_longer_fit(qtbot):
    model = StationModel()
    station = FakeStation()
    model.set_station(station)
    full = SolveThread("full", split_solver=fake_split)  # started below: until then jobs wait
    connect_workers(model, {"full": full})
    model.set_split(False)
    assert full.pending() == 2  # each projector alone
    model.set_split(True)
    assert full.pending() == 1  # the two single jobs dropped, the pair's job waits
    results = []
    full.solved.connect(results.append)
    full.start()
    try:
        qtbot.waitUntil(lambda: len(results) == 2, timeout=3000)
    finally:
        full.stop()
    assert station.pairs == [(("left", "right"), "sand", 1.0)] and station.solved == [
        ("left", "sand", 1.0),
        ("right", "sand", 1.0),
    ]  # solved by the split only
    assert all(r.job.pair == ("left", "right") for r in results)


class BrokenStation(FakeStation):
    def solve(self, name, variant, options=SolveOptions(), pose=None, scale=1.0, geometry=None, refine_stray=True):
        if variant == "red":
            raise ColorstationError("no LUT for red", key="variants.red")
        return super().solve(name, variant, options, pose, scale, geometry, refine_stray)


def test_failures_are_reported_and_the_thread_goes_on(qtbot, worker):
    model = StationModel()
    model.set_station(BrokenStation())
    errors, results = [], []
    model.events.error.connect(errors.append)
    connect_workers(model, {"preview": worker})
    model.set_variant("red")
    qtbot.waitUntil(lambda: len(errors) == 2, timeout=3000)  # both projectors
    assert "no LUT for red" in errors[0] and "(preview)" in errors[0]
    model.events.frame.connect(lambda name, kind: results.append(name))
    model.set_variant("sand")
    qtbot.waitUntil(lambda: sorted(results) == ["left", "right"], timeout=3000)


def test_stop_drops_pending_jobs_and_joins(qtbot):
    thread = SolveThread("full")
    thread.start()
    model = StationModel()
    model.set_station(FakeStation(delay=0.2))
    for job in _jobs(model, [0.0, 0.1]):
        thread.submit(job)
    thread.stop()
    assert not thread.isRunning() and thread.completed <= 1


def test_scene_loader_warms_up_and_reports_errors(qtbot):
    loader = SceneLoader("fake.toml", SolveOptions(), "red", factory=lambda path: FakeStation(path))
    with qtbot.waitSignal(loader.loaded, timeout=3000) as blocker:
        loader.start()
    loader.wait()
    station = blocker.args[0]
    assert sorted(station.solved) == [("left", "red", 0.05), ("right", "red", 0.05)]
    bad = SceneLoader("fake.toml", SolveOptions(), "chrome", factory=lambda path: FakeStation(path))
    with qtbot.waitSignal(bad.failed, timeout=3000) as blocker:
        bad.start()
    bad.wait()
    assert "unknown variant 'chrome'" in blocker.args[0]

    def missing(path):
        raise ColorstationError("file not found", file=path)

    gone = SceneLoader("nowhere.toml", SolveOptions(), factory=missing)
    with qtbot.waitSignal(gone.failed, timeout=3000) as blocker:
        gone.start()
    gone.wait()
    assert blocker.args[0] == "nowhere.toml: file not found"
