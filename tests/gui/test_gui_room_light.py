"""Station → Re-read room light…: the simulated session in the dialog, the drift banner, adopt and back."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from PyQt6.QtCore import Qt
from scene_factory import build_scene
from session_dialogs import journal_readings, wait_until_idle

from colorstation.errors import ColorstationError
from colorstation.scene import load_scene
from gui.dialogs.ambient import RoomBanner, RoomLight, RoomLightDialog
from gui.model.review import StationModel


class ReLitStation:
    """The station's part the room light uses: a scene, and itself under another room (no solving here)."""

    def __init__(self, scene):
        self.scene = scene

    def under_room(self, irradiance):
        return ReLitStation(replace(self.scene, ambient=replace(self.scene.ambient, irradiance=irradiance)))


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return load_scene(build_scene(tmp_path_factory.mktemp("gui_room"), grid=3))


def read(qtbot, scene, directory, level):
    """Run the dialog's simulated session at ``level`` % of the scene's room; returns what ``read`` carried."""
    dialog = RoomLightDialog(scene, session_dir=str(directory))
    qtbot.addWidget(dialog)
    dialog.level.setValue(level)
    dialog.repeat.setValue(2)
    with qtbot.waitSignal(dialog.read, timeout=60000) as signal:
        qtbot.mouseClick(dialog.start_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: not dialog.running(), timeout=10000)
    assert "2 readings" in dialog.status.text()
    return signal.args


def test_re_read_room_solves_under_it_and_the_banner_follows_the_drift(qtbot, scene, tmp_path):
    model = StationModel()
    original = ReLitStation(scene)
    model.set_station(original)
    requests = []
    model.events.request.connect(requests.append)
    banner = RoomBanner()
    qtbot.addWidget(banner)
    notes = []
    room = RoomLight(model, banner, notes.append)

    # the same room: solved again under the reading, no banner
    same = read(qtbot, scene, tmp_path / "same", 100.0)
    room.apply(*same)
    assert banner.isHidden() and "within" in notes[-1]
    assert model.station is not original and set(requests) == set(scene.projectors)
    assert np.allclose(model.scene.ambient.irradiance, scene.ambient.irradiance, rtol=0.01)

    # a brighter room: the banner names the drift; back to the reference room
    brighter = read(qtbot, scene, tmp_path / "brighter", 130.0)
    room.apply(*brighter)
    assert not banner.isHidden() and "ΔE*ab" in banner.text.text() and "threshold 1" in banner.text.text()
    assert np.allclose(model.scene.ambient.irradiance, 1.3 * scene.ambient.irradiance, rtol=0.01)
    qtbot.mouseClick(banner.revert_button, Qt.MouseButton.LeftButton)
    assert model.station is original and banner.isHidden()

    # adopt it: the banner goes, the scene line is offered, the reading is the new reference
    room.apply(*brighter)
    qtbot.mouseClick(banner.adopt_button, Qt.MouseButton.LeftButton)
    assert banner.isHidden() and '[ambient] irradiance = "' in notes[-1] and "brighter" in notes[-1]
    room.apply(*brighter)
    assert banner.isHidden() and room.drift.delta_E < 0.05
    # a looser threshold: the scene's own room is no drift from the brighter one either
    result, reflectance, _ = same
    room.apply(result, reflectance, 50.0)
    assert banner.isHidden() and room.drift.delta_E > 1
    # a reading taken for another scene (opened while it was read) is not applied
    before = model.station
    room.apply(*brighter, scene_source=scene.source.parent / "other.toml")
    assert model.station is before and "another scene" in notes[-1]


def test_set_room_refuses_another_scene(scene, tmp_path):
    model = StationModel()
    model.set_station(ReLitStation(scene))
    other = load_scene(build_scene(tmp_path / "other", grid=3))
    with pytest.raises(ColorstationError, match="another scene"):
        model.set_room(ReLitStation(other))


def test_window_re_solves_under_a_brighter_room_and_raises_the_banner(qtbot, scene, tmp_path):
    from colorstation.station import Station
    from gui.app import MainWindow

    # the real engine (grid 3 would fit the LUT model on load: a minute, not what is tested)
    w = MainWindow(station_factory=lambda path: Station(path, lut_model="off"))
    qtbot.addWidget(w)
    w.open_scene(str(scene.source))
    name = next(iter(scene.projectors))

    def full():
        state = w.model.projectors.get(name)
        solved = None if state is None else state.frames.get("full")
        return solved if solved is not None and solved.job.station is w.model.station else None

    qtbot.waitUntil(lambda: full() is not None, timeout=120000)
    before = full().frame
    w.room.apply(*read(qtbot, scene, tmp_path / "bright", 1000.0))
    assert not w.room_banner.isHidden() and "ΔE*ab" in w.room_banner.text.text()
    qtbot.waitUntil(lambda: full() is not None, timeout=120000)
    after = full().frame
    on = np.isfinite(before.delta_E) & np.isfinite(after.delta_E)
    assert np.nanmean(after.rgb[on]) < np.nanmean(before.rgb[on])
    # ten times the room light: more than the desired colours reflect, so the projector cannot take it
    # away; the prediction and the ΔE heat map show it
    assert np.nanmean(before.delta_E[on]) < 0.5 and np.nanmean(after.delta_E[on]) > 5
    w.shutdown()


def test_a_resumed_session_whose_journal_was_repaired_says_so_in_the_dialog(qtbot, scene, tmp_path):
    directory = tmp_path / "torn"
    dialog = RoomLightDialog(scene, session_dir=str(directory))
    qtbot.addWidget(dialog)
    dialog.repeat.setValue(2)
    qtbot.mouseClick(dialog.start_button, Qt.MouseButton.LeftButton)
    wait_until_idle(qtbot, dialog)
    assert "2 readings" in dialog.status.text() and "warning" not in dialog.status.text()

    # a power cut tore the last line: the resume drops it, reads on and the dialog shows the repair
    journal = directory / "journal.jsonl"
    journal.write_bytes(journal.read_bytes() + b'{"type":"rea')
    with qtbot.waitSignal(dialog.read, timeout=60000):
        qtbot.mouseClick(dialog.start_button, Qt.MouseButton.LeftButton)
    wait_until_idle(qtbot, dialog)
    lines = dialog.status.text().splitlines()
    assert lines[0].startswith("2 readings"), lines
    assert len(lines) == 2 and lines[1].startswith(f"warning: {journal}: journal repaired: 12 bytes"), lines
    assert len(journal_readings(directory)) == 2
