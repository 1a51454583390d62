"""The ΔE validation dialog: simulated runs, aiming on the projector, resume, errors, ``validate-gui``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from session_dialogs import journal_readings, wait_until_idle

from colorstation.cli import build_parser
from colorstation.validation.measure import SpectrumInstrument
from gui import cli as gui_cli
from gui.dialogs.validate import ValidateSetup, ValidateWindow
from gui.model.imaging import drive_image

SCENE = Path(__file__).resolve().parents[2] / "measurements" / "demo" / "scene.toml"


@pytest.fixture(scope="module")
def station():
    from colorstation.station import Station

    return Station(SCENE)  # loaded once: every dialog here reuses it


def _window(qtbot, tmp_path, station, **options) -> ValidateWindow:
    options = {"simulate": True, "points": 4, **options}
    setup = ValidateSetup(str(SCENE), "sand", "main", str(tmp_path / "out"), **options)
    window = ValidateWindow(setup, station)
    qtbot.addWidget(window)
    window.show()
    return window


def _journal_points(out: Path) -> list[int]:
    return [r["point"] for r in journal_readings(out)]


def _array(image) -> np.ndarray:
    """A QImage (RGB888) as an (h, w, 3) uint8 array."""
    bits = image.constBits()
    bits.setsize(image.sizeInBytes())
    rows = np.frombuffer(bits, np.uint8).reshape(image.height(), image.bytesPerLine())
    return rows[:, : 3 * image.width()].reshape(image.height(), image.width(), 3).copy()


def test_simulated_validation_runs_to_the_report(qtbot, tmp_path, station, monkeypatch):
    window = _window(qtbot, tmp_path, station)
    window.start()
    wait_until_idle(qtbot, window)
    assert window.result is not None, window.status.text()
    assert window.verdict.text().startswith("passed")
    for name in ("report.html", "report.json", "points.csv", "plan.json", "main.rgb.png"):
        assert (tmp_path / "out" / name).exists()
    assert window.done_label.text().startswith("points 4 / 4") and window.bar.value() == 4
    assert window.last_label.text().startswith("last ΔE ") and "mean" in window.stats_label.text()
    assert not window.aimer.window.isVisible()  # the projector window goes away at the end
    opened = []
    monkeypatch.setattr("gui.dialogs.validate.QDesktopServices.openUrl", opened.append)
    window.report_button.click()
    assert [u.toLocalFile() for u in opened] == [str((tmp_path / "out" / "report.html").resolve())]


def test_pause_waits_for_measure_and_reads_the_plain_image(qtbot, tmp_path, station, monkeypatch):
    from colorstation.validation.run import plan_points

    frame, points = plan_points(station, "sand", "main", points=4)
    plain = drive_image(frame)
    window = _window(qtbot, tmp_path, station, pause=True)
    seen = []  # at each reading: the marker and the image the projector window shows
    measure = SpectrumInstrument.measure

    def watched(instrument):
        shown = window.aimer.window
        seen.append((shown.marker, _array(shown.shown_image())))
        return measure(instrument)

    monkeypatch.setattr(SpectrumInstrument, "measure", watched)
    window.start()
    for k, point in enumerate(points):
        qtbot.waitUntil(window.measure_button.isEnabled, timeout=60_000)
        qtbot.wait(50)
        assert len(seen) == k  # waiting: nothing read yet
        assert window.aimer.window.marker == (point.pixel, point.index)
        assert (
            f"pixel {point.pixel[0]}, {point.pixel[1]}" in window.where.text() and point.material in window.where.text()
        )
        u, v = point.pixel
        near = (slice(max(v - 30, 0), v + 31), slice(max(u - 30, 0), u + 31))
        marked = _array(window.aimer.window.shown_image())
        assert marked.shape == plain.shape and (marked[near] != plain[near]).any()
        window.measure_button.click()
        qtbot.waitUntil(lambda k=k: len(seen) == k + 1, timeout=10000)
        marker, image = seen[k]
        assert marker is None and np.array_equal(image, plain)
    wait_until_idle(qtbot, window)
    assert window.result is not None, window.status.text()
    assert window.verdict.text().startswith("passed")


def test_stop_then_start_resumes_without_measuring_again(qtbot, tmp_path, station):
    window = _window(qtbot, tmp_path, station, points=5)
    window.start()
    window.worker.measured.connect(lambda *_: window.stop())
    wait_until_idle(qtbot, window)
    assert window.result is None and "Start resumes" in window.status.text()
    assert window.start_button.text() == "Resume"
    first = _journal_points(tmp_path / "out")
    assert 1 <= len(first) < 5
    window.start()
    wait_until_idle(qtbot, window)
    assert window.result is not None, window.status.text()
    outcome = window.result.outcome
    assert (outcome.resumed_from, outcome.measured_now) == (len(first), 5 - len(first))
    done = _journal_points(tmp_path / "out")
    assert done[: len(first)] == first and sorted(done) == [1, 2, 3, 4, 5]


def test_instrument_errors_are_shown_in_the_dialog(qtbot, tmp_path, station):
    window = _window(qtbot, tmp_path, station)
    window.simulate.setChecked(False)
    window.instrument.setCurrentText("cs2000")
    window.start()  # no port
    wait_until_idle(qtbot, window)
    assert window.result is None and "no instrument port" in window.status.text()
    window.port.setText(str(tmp_path / "no-such-port"))
    window.start()
    wait_until_idle(qtbot, window)
    text = window.status.text()
    assert window.result is None and "no-such-port" in text and "Traceback" not in text
    assert "#d33" in window.status.styleSheet() and window.start_button.isEnabled()


def test_validate_gui_command_builds_the_setup(tmp_path):
    options = "--variant sand --projector main --simulate --points 6 --screen 1 --metric de2000"
    args = build_parser().parse_args(["validate-gui", str(SCENE), *options.split()])
    assert args.func is gui_cli.run_validate
    setup = ValidateSetup.from_args(args)
    assert (setup.variant, setup.projector, setup.simulate, setup.points, setup.screen, setup.metric) == (
        "sand",
        "main",
        True,
        6,
        1,
        "de2000",
    )
    with pytest.raises(SystemExit):
        build_parser().parse_args(["validate-gui", str(SCENE), "--variant", "sand"])


def test_validate_gui_connection_options_reach_the_driver():
    from colorstation.cli.instrument import driver_options

    options = "--variant sand --projector main --instrument pr670 --port /dev/ttyACM0 --eol lf --baud 19200 --timeout 7"
    setup = ValidateSetup.from_args(build_parser().parse_args(["validate-gui", str(SCENE), *options.split()]))
    assert setup.timeout == pytest.approx(7.0)
    assert driver_options(setup.instrument, setup) == {"baudrate": 19200, "eol": "lf"}
