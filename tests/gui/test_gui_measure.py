"""The LUT measurement GUI: patch display, measurement dialog, ``colorstation measure-gui``."""

from __future__ import annotations

import threading

import pytest
from PyQt6.QtGui import QColor
from session_dialogs import journal_readings, wait_until_idle

from colorstation.cli import build_parser
from gui import cli as gui_cli
from gui.dialogs.measure import MeasureSetup, MeasureWindow
from gui.outputs.patch_display import QtPatchDisplay, drive_8bit


def test_drive_values_become_rounded_8_bit():
    assert drive_8bit([0.0, 0.5, 1.0]) == (0, 128, 255)
    assert drive_8bit([0.002, 0.998, 1.5]) == (1, 254, 255)


def test_patch_display_shows_the_colour_asked_from_a_worker_thread(qtbot):
    display = QtPatchDisplay(None)
    qtbot.addWidget(display.window)
    done = threading.Event()

    def worker():
        display.show([1.0, 0.5, 0.2])
        done.set()

    thread = threading.Thread(target=worker)
    thread.start()
    qtbot.waitUntil(done.is_set, timeout=5000)  # show() returns once the UI thread has repainted
    thread.join()
    assert display.window.isVisible() and display.shown == (255, 128, 51)
    image = display.window.grab().toImage()
    for x, y in ((0, 0), (image.width() // 2, image.height() // 2), (image.width() - 1, image.height() - 1)):
        assert image.pixelColor(x, y) == QColor(255, 128, 51)
    display.show([0.0, 0.0, 1.0])  # from the UI thread itself: applied directly
    assert display.window.grab().toImage().pixelColor(3, 3) == QColor(0, 0, 255)
    display.close()
    assert not display.window.isVisible()


def _window(qtbot, tmp_path, **options) -> MeasureWindow:
    window = MeasureWindow(MeasureSetup("cs2000", str(tmp_path / "session"), grid=2, simulate=True, **options))
    qtbot.addWidget(window)
    window.show()
    return window


def _patch_nodes(session) -> list:
    return [tuple(r["node"]) for r in journal_readings(session) if r["role"] == "patch"]


def test_simulated_session_runs_to_completion(qtbot, tmp_path):
    window = _window(qtbot, tmp_path)
    window.start()
    wait_until_idle(qtbot, window)
    assert window.result is not None, window.status.text()
    assert window.bar.value() == window.bar.maximum() == 8
    assert (tmp_path / "session" / "measurement.ti3").exists()
    assert window.patches.text() == "patches 8 / 8"
    assert window.last_Y.text().startswith("last Y ") and "cd/m²" in window.last_Y.text()
    assert "done:" in window.status.text()
    assert not window.display.window.isVisible()  # the patch window goes away when the session ends


def test_stop_then_resume_measures_every_patch_once(qtbot, tmp_path):
    window = _window(qtbot, tmp_path, patch_seconds=0.05, drift_every=4)
    window.start()
    window.worker.progressed.connect(lambda p: window.stop())
    wait_until_idle(qtbot, window)
    assert window.result is None
    assert "Start resumes" in window.status.text() and window.start_button.text() == "Resume"
    first = _patch_nodes(tmp_path / "session")
    assert 1 <= len(first) < 8
    window.start()
    wait_until_idle(qtbot, window)
    assert window.result is not None, window.status.text()
    assert window.result.resumed_from == len(first)
    nodes = _patch_nodes(tmp_path / "session")
    assert len(nodes) == len(set(nodes)) == 8
    assert window.drift.text().startswith("drift after ")
    assert window.bar.value() == 8


def test_errors_are_shown_in_the_dialog(qtbot, tmp_path):
    window = _window(qtbot, tmp_path)
    window.simulate.setChecked(False)  # a real instrument without a port
    window.start()
    wait_until_idle(qtbot, window)
    assert window.result is None and "no instrument port" in window.status.text()
    window.simulate.setChecked(True)
    window.nodes.setText("0,abc")
    window.start()
    wait_until_idle(qtbot, window)
    assert window.result is None and "--nodes" in window.status.text()


def test_closing_while_measuring_stops_first(qtbot, tmp_path):
    window = _window(qtbot, tmp_path, patch_seconds=0.05)
    window.start()
    qtbot.waitUntil(lambda: window.bar.value() >= 1, timeout=10000)
    window.close()
    assert window.isVisible()  # waits for the patch in progress
    qtbot.waitUntil(lambda: not window.isVisible(), timeout=10000)
    assert not window.running() and window.result is None


def test_measure_gui_command_is_registered_and_builds_the_setup(tmp_path):
    options = "--instrument cs2000 --grid 3 --screen 1 --simulate"
    argv = ["measure-gui", "--session", str(tmp_path), *options.split()]
    args = build_parser().parse_args(argv)
    assert args.func is gui_cli.run_measure
    setup = MeasureSetup.from_args(args)
    assert (setup.instrument, setup.grid, setup.nodes, setup.screen, setup.simulate) == ("cs2000", 3, None, 1, True)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["measure-gui", "--instrument", "cs2000", "--session", str(tmp_path)])
