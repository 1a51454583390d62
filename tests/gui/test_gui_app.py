"""The main window on a fake station (offscreen): states, controls, views, outputs."""

from __future__ import annotations

import socket

import numpy as np
import pytest
from PyQt6.QtCore import QPoint, QPointF, Qt
from PyQt6.QtGui import QColor
from PyQt6.QtTest import QTest
from PyQt6.QtWidgets import QMenu
from test_gui_models import AUTO_OFFSET, VARIANTS, FakeStation, fake_split

from colorstation.errors import ColorstationError
from colorstation.poses import Pose, look_at
from colorstation.solve.frame import MASK_FALLBACK, MASK_IN_GAMUT
from colorstation.tracking.replay import TrajectorySample, encode_datagram, write_trajectory
from gui.app import MainWindow
from gui.model import imaging
from gui.views.projector_table import COLUMNS

# A wait for the window's worker threads, not a speed figure: another test worker may hold the other core.
READY_MS = 30_000


def _ready(w) -> bool:
    states = w.model.projectors.values()
    return bool(states) and all({"preview", "full"} <= set(s.frames) for s in states)


@pytest.fixture
def window(qtbot):
    w = MainWindow(station_factory=lambda path: FakeStation(path), split_solver=fake_split)
    qtbot.addWidget(w)
    w.show()
    w.open_scene("fake/scene.toml")
    qtbot.waitUntil(lambda: _ready(w), timeout=READY_MS)
    yield w
    w.close()
    assert not any(t.isRunning() for t in w.workers.values())
    assert w.feeds.tracking is None


def _shown_variant(w, name="left"):
    return w.model.projectors[name].display_frame().job.variant


def test_window_opens_the_scene_and_shows_both_projectors(window):
    w = window
    assert [w.tabs.tabText(i) for i in range(w.tabs.count())] == ["left", "right"]
    assert w.windowTitle() == "colorstation — Fake panel — sand"
    w.table.refresh()
    row = [w.table.item(0, c).text() for c in range(w.table.columnCount())]
    assert row[:3] == ["left", "scene", "ready"]
    assert row[3].endswith("%") and row[4] == "20.0 / 20.0 / 20.0"
    assert row[COLUMNS.index("LUT")] == "12×12×12 measured"
    lut = w.table.item(1, COLUMNS.index("LUT"))
    assert lut.text() == "5×5×5 model · leave-out ΔE 0.05 / 0.20"
    assert "0.05 / 0.20 between them (leave-out)" in lut.toolTip()
    panel = w.panels["left"]
    assert panel.shown.text().startswith("full 80 × 60")
    assert panel.view.item.pixmap().width() == 80


def test_review_controls_change_the_model_and_the_frames(qtbot, window):
    w = window
    w.review.variant.setCurrentText("red")
    assert w.model.variant == "red"
    qtbot.waitUntil(lambda: _shown_variant(w) == "red", timeout=3000)
    w.review.out_of_gamut.setCurrentIndex(w.review.out_of_gamut.findData("clip"))
    assert w.model.options.out_of_gamut == "clip"
    w.review.A_g.setValue(-5.0)
    w.review.S_g.setValue(1.2)
    assert (w.model.options.lightness_offset, w.model.options.lightness_scale) == (-5.0, 1.2)
    qtbot.waitUntil(lambda: w.model.projectors["left"].display_frame().job.options == w.model.options, timeout=3000)
    values = w.panels["left"].pixel_values(40, 30)
    assert np.allclose(values["desired_Lab"], np.array(VARIANTS["red"]) + [-5, 0, 0])
    w.model.set_options(lightness_scale=1.0, lightness_offset=0.0)  # the model speaks, the panel follows
    assert (w.review.S_g.value(), w.review.A_g.value()) == (1.0, 0.0)
    w.review.step_variant(+1)
    assert w.model.variant == "sand"


def test_lightness_offset_auto_is_chosen_by_the_solve_and_shown(qtbot, window):
    w = window
    w.review.A_g_auto.setChecked(True)
    assert w.model.options.lightness_offset == "auto"
    assert not w.review.A_g.isEnabled()
    qtbot.waitUntil(lambda: w.model.projectors["left"].display_frame().job.options == w.model.options, timeout=3000)
    qtbot.waitUntil(lambda: w.review.A_g.value() == AUTO_OFFSET, timeout=3000)
    w.review.A_g_auto.setChecked(False)
    assert w.model.options.lightness_offset == AUTO_OFFSET and w.review.A_g.isEnabled()


def _pixels(image) -> np.ndarray:
    image = image.convertToFormat(image.Format.Format_RGB888)
    ptr = image.constBits()
    ptr.setsize(image.sizeInBytes())
    rows = np.frombuffer(ptr, np.uint8).reshape(image.height(), image.bytesPerLine())
    return rows[:, : 3 * image.width()].reshape(image.height(), image.width(), 3).copy()


def test_display_mode_heat_map_and_overlay_toggle(qtbot, window):
    w = window
    panel = w.panels["left"]
    frame = w.model.projectors["left"].display_frame().frame
    XYZ_n = w.model.scene.white.XYZ_n
    w.display.set_mode("heatmap")
    assert w.review.mode.currentData() == "heatmap"
    shown = _pixels(panel.view.item.pixmap().toImage())
    assert np.array_equal(shown, imaging.compose(frame, "heatmap", XYZ_n, 1.0))
    assert (shown[frame.mask == MASK_FALLBACK] == imaging.HEAT_LUT[255]).all(axis=1).any()
    w.display.set_mode("appearance")
    w.review.overlay.setChecked(False)
    assert not w.display.overlay
    shown = _pixels(panel.view.item.pixmap().toImage())
    assert np.array_equal(shown, imaging.compose(frame, "appearance", XYZ_n, 1.0, overlay=False))
    assert not (shown == imaging.FALLBACK_COLOUR).all(axis=-1).any()


def test_display_mode_indirect_share_from_the_view_menu(qtbot, window):
    w = window
    panel = w.panels["left"]
    frame = w.model.projectors["left"].display_frame().frame
    actions = {a.text(): a for menu in w.menuBar().findChildren(QMenu) for a in menu.actions()}
    actions["&Indirect light share"].trigger()
    assert w.display.mode == "indirect" and w.review.mode.currentData() == "indirect"
    shown = _pixels(panel.view.item.pixmap().toImage())
    assert np.array_equal(shown, imaging.compose(frame, "indirect", w.model.scene.white.XYZ_n, 1.0))
    assert (shown[frame.mask == MASK_IN_GAMUT] == imaging.HEAT_LUT[0]).all()  # no interreflection here
    panel.legend.grab()  # the legend paints its indirect-share scale
    w.display.set_mode("appearance")


def test_pixel_readout_under_the_mouse(qtbot, window):
    w = window
    panel = w.panels["left"]
    view = panel.view
    view.fit()

    def hover(x: float, y: float, expected: str) -> bool:
        # moved again on every poll: a later frame can re-fit the view, and the offscreen
        # platform may coalesce a move into one sent just before
        QTest.mouseMove(view.viewport(), view.mapFromScene(QPointF(x, y)))
        return expected in panel.readout.text()

    qtbot.waitUntil(lambda: hover(40.5, 30.5, "pixel 40, 30"), timeout=3000)
    text = panel.readout.text()
    assert "in gamut" in text and "desired L*a*b*  64.0" in text and "drive RGB 0.500 0.500 0.500" in text
    qtbot.waitUntil(lambda: hover(3.5, 30.5, "pixel 3, 30 · off object"), timeout=3000)


def test_zoom_pan_and_fit(window):
    view = window.panels["left"].view
    view.set_zoom(4.0)
    assert view.zoom() == pytest.approx(4.0)
    view.set_zoom(1e6)
    assert view.zoom() == pytest.approx(40.0)  # clamped
    QTest.keyClick(view, Qt.Key.Key_1)
    assert view.zoom() == pytest.approx(1.0)
    QTest.keyClick(view, Qt.Key.Key_F)
    vp = view.viewport()
    assert view.zoom() == pytest.approx(min(vp.width() / 80, vp.height() / 60), rel=0.05)


def test_manual_pose_moves_the_overlay(qtbot, window):
    w = window
    panel = w.pose_panel
    panel.projector.setCurrentText("left")
    panel.sources.button(1).click()
    assert w.model.projectors["left"].source == "manual"
    panel.translation[0].setValue(0.2)
    assert w.model.projectors["left"].pose.position[0] == pytest.approx(0.1)
    qtbot.waitUntil(
        lambda: w.model.projectors["left"].display_frame().job.pose.position[0] == pytest.approx(0.1), timeout=3000
    )
    panel.angles[0].setValue(10.0)
    assert not np.allclose(w.model.projectors["left"].pose.rotation, w.model.projectors["left"].scene_pose.rotation)
    panel.projector.setCurrentText("right")
    assert panel.translation[0].value() == 0.0  # each projector keeps its own nudge
    panel.projector.setCurrentText("left")
    assert (panel.translation[0].value(), panel.angles[0].value()) == (0.2, 10.0)
    panel._manual_reset()
    assert np.allclose(w.model.projectors["left"].pose.position, w.model.projectors["left"].scene_pose.position)
    panel.sources.button(3).click()  # right has no tracking; left has
    assert w.model.projectors["left"].source == "tracking"
    panel.projector.setCurrentText("right")
    assert not panel.sources.button(3).isEnabled()


def test_trajectory_plays_and_pauses(qtbot, window, tmp_path):
    w = window
    path = tmp_path / "sweep.jsonl"
    xs = np.linspace(-0.1, 0.2, 30)
    write_trajectory(path, [TrajectorySample(look_at((x, -0.2, 1.5), (x, 0, 0))) for x in xs])
    w.pose_panel.projector.setCurrentText("left")
    w.pose_panel.load_trajectory(path)
    assert w.model.projectors["left"].source == "trajectory"
    assert "sweep.jsonl · 30 poses" in w.pose_panel.file_label.text()
    w.pose_panel.toggle_play()
    qtbot.waitUntil(lambda: w.model.projectors["left"].pose.position[0] > 0.05, timeout=3000)
    qtbot.waitUntil(lambda: w.model.projectors["left"].display_frame().job.pose.position[0] > 0.0, timeout=3000)
    w.pose_panel.toggle_play()
    player = w.feeds.players["left"]
    assert not player.playing
    w.pose_panel.refresh_status()
    assert w.pose_panel.play_button.text() == "Play"
    assert w.pose_panel.slider.maximum() == int(player.duration * 1000)


def test_live_tracking_follows_then_marks_lost_and_freezes(qtbot, window):
    w = window
    panel = w.pose_panel
    panel.projector.setCurrentText("left")
    panel.lost_after.setValue(300)
    panel.address.setText("127.0.0.1:0")
    panel.listen_button.click()
    assert w.feeds.tracking is not None and panel.listen_button.text() == "Stop"
    panel.sources.button(3).click()
    qtbot.waitUntil(lambda: w.model.projectors["left"].tracking_lost, timeout=2000)
    assert w.panels["left"].view.banner.startswith("TRACKING LOST")
    port = w.feeds.tracking.address[1]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(encode_datagram(1, None, {1: Pose(np.eye(3), np.array([0.05, -0.2, 1.5]))}), ("127.0.0.1", port))
    qtbot.waitUntil(lambda: not w.model.projectors["left"].tracking_lost, timeout=2000)
    assert w.panels["left"].view.banner is None
    qtbot.waitUntil(
        lambda: w.model.projectors["left"].display_frame().job.pose.position[0] == pytest.approx(0.05), timeout=3000
    )
    qtbot.waitUntil(lambda: w.model.projectors["left"].tracking_lost, timeout=2000)  # no more packets
    frozen = w.model.projectors["left"].frames["preview"]
    w.model.set_variant("red")
    qtbot.waitUntil(lambda: _shown_variant(w, "right") == "red", timeout=3000)  # the other one follows
    assert w.model.projectors["left"].frames["preview"] is frozen  # image frozen while lost
    w.table.refresh()
    assert w.table.item(0, 2).text() == "TRACKING LOST"
    panel.refresh_status()
    assert "LOST · body 1" in panel.tracking_label.text()
    panel.listen_button.click()
    assert w.feeds.tracking is None


def test_outputs_full_screen_one_to_one_and_test_pattern(qtbot, window):
    w = window
    w.outputs.show_output("left", True)
    out = w.outputs.windows["left"]
    qtbot.waitUntil(out.isVisible, timeout=2000)
    assert out.isFullScreen()
    assert (out.image.width(), out.image.height()) == (80, 60)
    grab = out.grab().toImage()
    frame = w.model.projectors["left"].frames["full"].frame
    assert grab.pixelColor(40, 30) == QColor(128, 128, 128)  # drive 0.5, unscaled at its pixel
    assert grab.pixelColor(85, 30) == QColor("black")  # beyond the projector's width
    assert frame.mask[30, 40] == 1
    w.outputs.set_test_pattern_all(True)
    assert out.show_pattern
    grab = out.grab().toImage()
    assert grab.pixelColor(0, 0) == QColor("white") and grab.pixelColor(79, 59) == QColor("white")
    assert grab.pixelColor(80, 59) == QColor("black")
    assert "≠ projector 80 × 60" in w.outputs.rows["left"][3].text()  # offscreen screen is 800 × 600
    QTest.keyClick(out, Qt.Key.Key_Escape)
    assert not out.isVisible()
    w.outputs.toggle_all()
    assert all(x.isVisible() for x in w.outputs.windows.values())
    w.outputs.toggle_all()
    assert not any(x.isVisible() for x in w.outputs.windows.values())


def test_scene_view_draws_mesh_frusta_and_the_mask_on_the_surface(qtbot, window):
    view = window.scene_view
    view.resize(480, 360)
    image = view.grab().toImage()
    assert view.render_ms > 0
    pixels = _pixels(image).reshape(-1, 3).astype(int)
    magenta = imaging.FALLBACK_COLOUR.astype(int)
    relief = pixels / np.maximum(magenta, 1)
    shaded_magenta = (pixels[:, 1] == 0) & (np.abs(relief[:, 0] - relief[:, 2]) < 0.02) & (pixels[:, 0] > 100)
    assert shaded_magenta.sum() > 50  # out-of-gamut pixels splatted on the panel (with relief shading)
    yellow = (pixels[:, 0] > 180) & (pixels[:, 1] > 130) & (pixels[:, 2] < 90)
    assert yellow.sum() > 50  # the first projector's frustum
    before = (view.camera.azimuth, view.camera.distance)
    QTest.mousePress(view, Qt.MouseButton.LeftButton, pos=QPoint(200, 200))
    QTest.mouseMove(view, QPoint(260, 220))
    QTest.mouseRelease(view, Qt.MouseButton.LeftButton, pos=QPoint(260, 220))
    assert view.camera.azimuth != before[0]
    QTest.keyClick(view, Qt.Key.Key_R)
    assert (view.camera.azimuth, view.camera.distance) == pytest.approx(before)


def test_keyboard_shortcuts_reach_the_controls(qtbot, window):
    w = window
    w.activateWindow()
    actions = {
        a.text(): a for menu in w.menuBar().findChildren(type(w.menuBar().actions()[0].menu())) for a in menu.actions()
    }
    assert actions["&Next variant"].shortcut().toString() == "]"
    actions["&Next variant"].trigger()
    assert w.model.variant == "red"
    actions["ΔE &heat map"].trigger()
    assert w.display.mode == "heatmap"
    actions["Out of gamut: clip"].trigger()
    assert w.model.options.out_of_gamut == "clip" and w.review.out_of_gamut.currentData() == "clip"
    assert actions["Out of gamut: clip"].isChecked()
    actions["Mark out-of-&gamut areas"].trigger()
    assert not w.display.overlay


def test_opening_another_scene_replaces_the_panels(qtbot, window):
    w = window
    old = dict(w.panels)
    listeners = len(w.model.events.frame._callbacks)
    w.open_scene("fake/other.toml", "red")
    qtbot.waitUntil(lambda: w.panels.keys() == old.keys() and w.panels["left"] is not old["left"], timeout=3000)
    qtbot.waitUntil(lambda: _ready(w), timeout=READY_MS)
    assert len(w.model.events.frame._callbacks) == listeners  # the old panels stopped listening
    assert w.model.variant == "red" and w.tabs.count() == 2


def test_a_scene_that_cannot_be_loaded_is_reported(qtbot):
    def missing(path):
        raise ColorstationError("file not found", file=path)

    w = MainWindow(station_factory=missing)
    qtbot.addWidget(w)
    errors = []
    w.model.events.error.connect(errors.append)
    w.open_scene("nowhere.toml")
    qtbot.waitUntil(lambda: bool(errors), timeout=3000)
    assert errors == ["cannot load the scene: nowhere.toml: file not found"]
    assert w.statusBar().currentMessage() == errors[0]
    w.close()


def test_scene_warnings_reach_the_status_bar(qtbot, recwarn):
    import warnings

    from colorstation.errors import SceneWarning

    def misspelt(path):
        warnings.warn(
            f"{path}: ambient.floor_raito: unknown key; did you mean 'floor_ratio'?", SceneWarning, stacklevel=2
        )
        return FakeStation(path)

    w = MainWindow(station_factory=misspelt, split_solver=fake_split)
    qtbot.addWidget(w)
    w.open_scene("fake/scene.toml")
    qtbot.waitUntil(lambda: "floor_raito" in w.statusBar().currentMessage(), timeout=READY_MS)
    assert "did you mean 'floor_ratio'" in w.statusBar().currentMessage()
    # and still go out as warnings (the terminal, for colorstation gui)
    assert any(issubclass(r.category, SceneWarning) and "floor_raito" in str(r.message) for r in recwarn)
    w.close()


def test_a_third_projector_is_solved_alone_and_the_review_panel_says_so(qtbot):
    def three_projectors(path):
        station = FakeStation(path)
        station.scene.projectors["middle"] = station.scene.projectors["right"]
        return station

    w = MainWindow(station_factory=three_projectors, split_solver=fake_split)
    qtbot.addWidget(w)
    w.show()
    w.open_scene("fake/three.toml")
    qtbot.waitUntil(lambda: _ready(w), timeout=READY_MS)
    note = w.review.split_note
    assert note.isVisibleTo(w.review) and "left and right are split" in note.text() and "middle" in note.text()
    assert w.model.projectors["left"].display_frame().job.pair == ("left", "right")
    assert w.model.projectors["middle"].display_frame().job.pair is None
    w.table.refresh()
    assert w.table.item(2, COLUMNS.index("Image shown")).text() == "alone"
    w.review.split.setChecked(False)
    assert not note.isVisibleTo(w.review)
    w.close()


def test_validate_from_the_app_takes_the_reviewed_pose_options_and_station(qtbot, window):
    from gui.dialogs.validate import ValidateWindow

    w = window
    w.model.set_source("left", "manual")
    moved = look_at((0.07, -0.2, 1.5), (0.07, 0, 0))
    w.model.set_pose("left", moved, "manual")
    w.model.set_options(out_of_gamut="nearest", lightness_offset=-2.0)
    w.tabs.setCurrentIndex(0)
    w._validate()
    dialogs = [d for d in w.findChildren(ValidateWindow)]
    assert len(dialogs) == 1
    setup = dialogs[0].setup
    assert (setup.projector, setup.variant, setup.out_of_gamut) == ("left", w.model.variant, "nearest")
    assert np.array_equal(setup.pose.position, moved.position) and setup.lightness == (1.0, -2.0)
    assert dialogs[0].station is w.model.station
    dialogs[0].reject()
