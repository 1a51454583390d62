"""Solve and load workers: latest wins, failures reported, threads joined."""

from __future__ import annotations

import pytest

from colorstation.compensate import SolveOptions
from colorstation.errors import ColorstationError
from colorstation.poses import look_at
from gui.jobs import solve_job
from gui.models import StationModel
from gui.workers import SceneLoader, SolveThread, connect_workers
from test_gui_models import FakeStation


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


class BrokenStation(FakeStation):
    def solve(self, name, variant, options=SolveOptions(), pose=None, scale=1.0, geometry=None):
        if variant == "red":
            raise ColorstationError("no LUT for red", key="variants.red")
        return super().solve(name, variant, options, pose, scale, geometry)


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
