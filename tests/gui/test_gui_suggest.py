"""Pose → Suggest poses…: search off the UI thread, heat map slice, ghost frusta, a click moves the projector."""

from __future__ import annotations

import numpy as np
import pytest
from scene_factory import build_scene

from colorstation.plan.search import SearchSettings
from colorstation.station import Station
from gui.dialogs.suggest import SuggestPosesDialog, default_region
from gui.model.planning import height_axis
from gui.model.review import DisplaySettings, StationModel
from gui.views.plan_overlay import box_edges
from gui.views.scene_view import SceneView

SETTINGS = SearchSettings(initial=6, rounds=1, population=4, verify_scale=0.1)
CELLS = (3, 2)


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    return Station(build_scene(tmp_path_factory.mktemp("gui_suggest"), grid=6))


@pytest.fixture
def model(station):
    m = StationModel()
    m.set_station(station, "sand")
    return m


def test_box_edges_are_the_twelve_edges():
    edges = box_edges(np.zeros(3), np.ones(3))
    assert edges.shape == (12, 2, 3)
    assert np.allclose(np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1), 1.0)


def test_default_region_surrounds_the_current_pose(model):
    region = default_region(model.scene, "main")
    here = model.scene.projectors["main"].pose.position
    assert np.all(region.position_min < here) and np.all(here < region.position_max)


def test_suggest_shows_heat_map_and_ghosts_and_moves_the_projector(qtbot, model):
    view = SceneView(model, DisplaySettings())
    qtbot.addWidget(view)
    view.resize(320, 240)
    dialog = SuggestPosesDialog(model, "main", view, settings=SETTINGS, cells=CELLS)
    qtbot.addWidget(dialog)
    with qtbot.waitSignal(dialog.searched, timeout=240_000):
        dialog.search()
    suggestion = dialog.suggestion
    assert suggestion is not None, dialog.status.text()
    assert 1 <= len(suggestion.top) <= 5 and dialog.table.rowCount() == len(suggestion.top)
    scores = [r.score for r in suggestion.top]
    assert scores == sorted(scores, reverse=True)
    overlay = view.plan_overlay
    assert overlay is suggestion.overlay and len(overlay.ghosts) == len(suggestion.top)
    assert overlay.heat_positions.shape == (6, 3) and np.all(np.isfinite(overlay.heat_scores))
    axis = height_axis(model.scene.ambient.up)
    here = model.projectors["main"].pose.position
    np.testing.assert_allclose(overlay.heat_positions[:, axis], here[axis])  # the slice at the current height
    assert not view.grab().isNull()  # the overlay paints
    dialog.apply(0)
    state = model.projectors["main"]
    assert state.source == "manual"
    np.testing.assert_allclose(state.pose.position, suggestion.top[0].poses["main"].position)
    dialog.move_to_position(overlay.heat_positions[0])
    np.testing.assert_allclose(model.projectors["main"].pose.position, overlay.heat_positions[0])
    dialog.reject()
    assert view.plan_overlay is None


def test_no_variant_is_a_message_not_a_search(qtbot, model):
    dialog = SuggestPosesDialog(model, "main", settings=SETTINGS, cells=CELLS)
    qtbot.addWidget(dialog)
    for i in range(dialog.variants.count()):
        dialog.variants.item(i).setCheckState(dialog.variants.item(i).checkState().Unchecked)
    dialog.search()
    assert "no variant chosen" in dialog.status.text() and dialog.thread is None
