"""The uniformity session in the measurement dialog, its spot on the projector, the report grid."""

from __future__ import annotations

import threading

import pytest
from PyQt6.QtGui import QColor
from scene_factory import build_scene
from session_dialogs import wait_until_idle

from gui.dialogs.measure import MeasureSetup, MeasureWindow
from gui.dialogs.uniformity import UniformityReportDialog
from gui.outputs.spot_display import QtSpotDisplay


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return build_scene(tmp_path_factory.mktemp("gui_uniformity"), grid=3)


def test_spot_display_lights_the_pixel_asked_and_nothing_else(qtbot):
    display = QtSpotDisplay((1400, 1050), None)
    qtbot.addWidget(display.window)
    done = threading.Event()

    def worker():
        display.show_spot((1050.0, 262.0), [1.0, 0.0, 0.0])
        done.set()

    thread = threading.Thread(target=worker)
    thread.start()
    qtbot.waitUntil(done.is_set, timeout=5000)
    thread.join()
    image = display.window.grab().toImage()
    w, h = image.width(), image.height()
    assert image.pixelColor(int(0.75 * w), int(0.25 * h)) == QColor(255, 0, 0)
    assert image.pixelColor(int(0.25 * w), int(0.75 * h)) == QColor(0, 0, 0)
    display.close()


def test_dialog_runs_a_simulated_uniformity_session_and_shows_the_grid(qtbot, tmp_path, scene):
    setup = MeasureSetup(
        "cs2000", str(tmp_path / "session"), simulate=True, scene=str(scene), kind="uniformity", lattice="3x3"
    )
    window = MeasureWindow(setup)
    qtbot.addWidget(window)
    window.show()
    assert window.kind.currentData() == "uniformity" and "uniformity" in window.windowTitle()
    window.start()
    wait_until_idle(qtbot, window, timeout_ms=60000)
    assert window.result is not None, window.status.text()
    assert (tmp_path / "session" / "uniformity.ti3").is_file()
    assert window.bar.value() == window.bar.maximum() == 40
    assert window.report.isVisible() and window.report.rowCount() == 3 and window.report.columnCount() == 3
    corner = window.report.item(0, 0).text()
    assert "warn" in corner and "ΔY -2" in corner  # the simulated top corners fall to about 75 %
    assert "WARN" in window.status.text()
    # the same file in the report dialog
    dialog = UniformityReportDialog(tmp_path / "session" / "uniformity.ti3")
    qtbot.addWidget(dialog)
    assert dialog.grid.rowCount() == 3 and "cells" in dialog.summary.text()


def test_dialog_measures_on_a_registered_wall(qtbot, tmp_path, scene):
    import json

    import numpy as np
    from scene_factory import default_pose

    from colorstation.io.uniformity import load_uniformity

    pose = default_pose()
    wall = {"rotation": pose.rotation.tolist(), "position": (pose.position + 1.7 * pose.rotation[:, 2]).tolist()}
    (tmp_path / "wall.json").write_text(json.dumps(wall))
    setup = MeasureSetup(
        "cs2000", str(tmp_path / "s"), simulate=True, scene=str(scene), kind="uniformity", lattice="2x2"
    )
    window = MeasureWindow(setup)
    qtbot.addWidget(window)
    window.wall_pose.setText(str(tmp_path / "wall.json"))
    assert not window.distance.isEnabled()
    window.start()
    qtbot.waitUntil(
        lambda: window.worker is not None and not window.running() and window.start_button.isEnabled(), timeout=60000
    )
    assert window.result is not None, window.status.text()
    m = load_uniformity(tmp_path / "s" / "uniformity.ti3")
    assert np.allclose(m.distance * m.cos_incidence, 1.7)  # the wall faces the projector 1.7 units ahead
