"""The split on the real engine: two projectors on a panel (tests/two_projector_factory.py)
at 280 × 210, previews at scale 0.2 (56 × 42), so a full split takes about a second."""

from __future__ import annotations

import numpy as np
import pytest
from test_gui_app import _pixels
from two_projector_factory import build_two_projector_scene, led_and_lamp

from colorstation.solve.frame import MASK_OVERLAP
from colorstation.station import Station
from gui.app import MainWindow
from gui.model import imaging
from gui.model.review import StationModel
from gui.workers import SolveThread

SCALE = 0.2  # the projectors are written at 280 × 210
PREVIEW_SCALE = 0.2
VARIANTS = {"vivid": {"clay": "lab = [55.0, 75.0, 30.0]", "primer": "lab = [60.0, -60.0, -20.0]"}}
SPLIT_TIMEOUT_MS = 240_000  # a hang guard: a first split fills a cold user cache (45 s at load 9)


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory):
    return build_two_projector_scene(tmp_path_factory.mktemp("two"), VARIANTS, models=led_and_lamp(), scale=SCALE)


@pytest.fixture(scope="module")
def station(scene_path):
    return Station(scene_path)


def overlap_pixels(solved) -> int:
    return int(np.sum(solved.frame.mask == MASK_OVERLAP))


def test_a_pair_job_answers_each_projector_with_its_split_image(qtbot, station):
    model = StationModel()
    model.set_preview_scale(PREVIEW_SCALE)
    model.set_station(station)
    thread = SolveThread("split")  # the engine's solve_overlapping
    results = []
    thread.solved.connect(results.append)
    thread.start()
    try:
        thread.submit(model.job("a", "split"))
        qtbot.waitUntil(lambda: len(results) == 2, timeout=SPLIT_TIMEOUT_MS)
    finally:
        thread.stop()
    assert [r.job.projector for r in results] == ["a", "b"]
    for solved in results:
        overlap = solved.stats["overlap"]
        assert solved.frame.mask.shape == (42, 56) and solved.geometry.width == 56
        assert overlap_pixels(solved) == overlap["solved"] > 0.5 * overlap["pixels"]  # class 3 in the overlap
        assert model.accept_frame(solved)
    assert model.projectors["a"].display_frame() is results[0]


def _shows_split(w, kind: str) -> bool:
    states = w.model.projectors
    return set(states) == {"a", "b"} and all(states[n].split_frame(kind) is not None for n in states)


def _row(w, name: str) -> dict[str, str]:
    w.table.refresh()
    r = list(w.model.projectors).index(name)
    return {w.table.horizontalHeaderItem(c).text(): w.table.item(r, c).text() for c in range(w.table.columnCount())}


def test_the_app_shows_both_projectors_split_and_toggles_the_split(qtbot, station, scene_path):
    w = MainWindow(station_factory=lambda path: station)
    qtbot.addWidget(w)
    w.model.set_preview_scale(PREVIEW_SCALE)
    w.show()
    w.open_scene(scene_path)
    try:
        qtbot.waitUntil(lambda: _shows_split(w, "full"), timeout=SPLIT_TIMEOUT_MS)
        assert w.review.split.isChecked() and w.review.split.isEnabled()
        for name, partner in (("a", "b"), ("b", "a")):
            shown = w.model.projectors[name].display_frame()
            assert shown.job.kind == "full" and overlap_pixels(shown) > 1000
            row = _row(w, name)
            overlap = shown.stats["overlap"]
            assert row["Image shown"] == f"split with {partner} (full)"
            figures = f"{overlap['role']}: {overlap['solved']} / {overlap['pixels']} px"
            assert row["Overlap reproduced"].startswith(figures)
        panel = w.panels["a"]
        assert " · split · " in panel.shown.text()
        image = _pixels(panel.view.item.pixmap().toImage())
        assert np.all(image == imaging.OVERLAP_COLOUR, axis=-1).sum() > 50  # the class-3 outline

        w.review.split.setChecked(False)
        assert not w.model.split
        qtbot.waitUntil(
            lambda: all(
                w.model.projectors[n].display_frame().job.pair is None
                and w.model.projectors[n].display_frame().job.kind == "full"
                for n in ("a", "b")
            ),
            timeout=SPLIT_TIMEOUT_MS,
        )
        assert all(overlap_pixels(w.model.projectors[n].display_frame()) == 0 for n in ("a", "b"))
        assert _row(w, "a")["Image shown"] == "alone" and _row(w, "a")["Overlap reproduced"] == "—"

        w.review.split.setChecked(True)  # the preview-scale split of these poses is still current
        assert all(overlap_pixels(w.model.projectors[n].display_frame()) > 0 for n in ("a", "b"))
        assert _row(w, "b")["Image shown"] == "split with a (split)"
        qtbot.waitUntil(lambda: _shows_split(w, "full"), timeout=SPLIT_TIMEOUT_MS)
    finally:
        w.close()
    assert not any(t.isRunning() for t in w.workers.values())
