"""Re-read the room light during a review: the dialog, the drift banner and what they change.

:class:`RoomLightDialog` runs ``colorstation measure ambient``'s session
(:func:`colorstation.cli.measure_ambient.read_room`, same journal: a session
started on the command line resumes here) off the UI thread, simulated or on a
real instrument. :class:`RoomLight` takes each reading: the station is solved
again under it (:meth:`colorstation.station.Station.under_room`; the
prediction, the ΔE heat map and the stats change), and when the white tile
moved more than the threshold from the reference room
(:func:`colorstation.measure.ambient.room_drift`) :class:`RoomBanner` says so,
with a button to adopt the new reading as the reference and one to go back to
the reference room.
"""

from __future__ import annotations

import argparse
from datetime import datetime
from pathlib import Path

import numpy as np
from PyQt6.QtCore import pyqtSignal
from PyQt6.QtWidgets import (
    QComboBox,
    QDoubleSpinBox,
    QFrame,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QSpinBox,
    QVBoxLayout,
)

from colorstation.measure.ambient import DRIFT_THRESHOLD
from gui.dialogs.session import MeasuringThread, SessionDialog, form

SIMULATED = "simulated"


class AmbientThread(MeasuringThread):
    """Runs an ambient session; ``succeeded`` carries (AmbientResult, tile reflectance (n_λ,))."""

    progressed = pyqtSignal(int, int)

    def __init__(self, scene, args: argparse.Namespace, parent=None):
        super().__init__(parent)
        self.scene, self.args = scene, args

    def _run(self):
        from colorstation.cli.instrument import driver_options
        from colorstation.cli.measure_ambient import read_room, session_parts, simulated_room

        a = self.args
        params, reflectance = session_parts(a, self.scene)
        room = simulated_room(self.scene, None, a.simulate_scale) if a.simulate else None
        result = read_room(
            params,
            reflectance,
            a.session,
            port=a.port,
            options=driver_options(params.instrument, a),
            room=room,
            seconds=a.simulate_seconds,
            progress=lambda done, total: self.progressed.emit(done, total),
            session_hook=self.keep,
        )
        return result, reflectance


class RoomLightDialog(SessionDialog):
    """Projector → Re-read room light…: instrument (or simulated), readings, threshold; ``read`` on success.

    ``read`` carries (AmbientResult, tile reflectance (n_λ,), threshold ΔE*ab).
    """

    read = pyqtSignal(object, object, float)

    def __init__(self, scene, session_dir: str | None = None, parent=None):
        super().__init__(parent)
        from colorstation.instruments.models import MODELS

        self.scene = scene
        self.setWindowTitle("Re-read room light")
        stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
        self.session = QLineEdit(session_dir or str(Path(scene.source).parent / f"ambient-{stamp}"))
        self.source = QComboBox()
        self.source.addItem("simulated instrument", SIMULATED)
        for model in MODELS:
            self.source.addItem(model, model)
        self.port = QLineEdit()
        self.port.setPlaceholderText("/dev/ttyACM0")
        self.repeat = QSpinBox(minimum=1, maximum=50, value=3)
        self.level = QDoubleSpinBox(minimum=0.0, maximum=1000.0, value=100.0, suffix=" %", decimals=1)
        self.level.setToolTip("simulated room: the scene's room light at this level")
        self.threshold = QDoubleSpinBox(minimum=0.0, maximum=50.0, value=DRIFT_THRESHOLD, decimals=2, singleStep=0.1)
        self.threshold.setToolTip("ΔE*ab of the white tile from the reference room that raises the banner")
        fields = form(
            (
                ("Session", self.session),
                ("Instrument", self.source),
                ("Port", self.port),
                ("Readings", self.repeat),
                ("Simulated room level", self.level),
                ("Drift threshold ΔE*ab", self.threshold),
            )
        )
        note = QLabel("Black every projector (or cap the lenses) and aim the instrument at the white tile.")
        note.setWordWrap(True)
        buttons = self.build_controls()
        layout = QVBoxLayout(self)
        layout.addLayout(fields)
        layout.addWidget(note)
        layout.addWidget(self.status)
        layout.addLayout(buttons)
        self.source.currentIndexChanged.connect(self._source_changed)
        self._source_changed()

    def _source_changed(self) -> None:
        simulate = self.source.currentData() == SIMULATED
        self.port.setEnabled(not simulate)
        self.level.setEnabled(simulate)

    def namespace(self) -> argparse.Namespace:
        """The options of ``measure ambient`` this dialog stands for."""
        simulate = self.source.currentData() == SIMULATED
        return argparse.Namespace(
            scene=str(self.scene.source),
            instrument=None if simulate else self.source.currentData(),
            port=self.port.text().strip() or None,
            simulate=simulate,
            session=self.session.text().strip(),
            tile=None,
            facing=None,
            repeat=self.repeat.value(),
            simulate_scale=self.level.value() / 100.0,
            simulate_seconds=0.0,
            baud=None,
            eol=None,
            spotread=None,
            spotread_mode="emissive",
        )

    def start(self) -> None:
        if self.running():
            return
        self.result = None
        worker = AmbientThread(self.scene, self.namespace(), self)
        worker.progressed.connect(lambda done, total: self.show_status(f"reading {done}/{total}"))
        worker.succeeded.connect(self._done)
        self.start_button.setEnabled(False)
        self.stop_button.setEnabled(True)
        self.start_worker(worker, "reading the white tile…")

    def _done(self, outcome) -> None:
        result, reflectance = outcome
        self.result = result
        self.show_status(f"{result.readings} readings, spread {100 * result.spread:.2f} % in Y → {result.path}")
        self.read.emit(result, reflectance, float(self.threshold.value()))

    def stop(self) -> None:
        if self.worker is not None:
            self.worker.request_stop()

    def release(self) -> None:
        """Nothing is shown on the projectors by this session."""


class RoomBanner(QFrame):
    """A strip above the views: the room light drifted; Adopt / Back to the reference room."""

    adopt = pyqtSignal()
    revert = pyqtSignal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("roomBanner")
        self.setStyleSheet("#roomBanner { background: #6b4a12; } QLabel { color: #fff; }")
        self.text = QLabel()
        self.text.setWordWrap(True)
        self.adopt_button = QPushButton("Adopt new reading")
        self.revert_button = QPushButton("Back to the reference room")
        self.adopt_button.clicked.connect(self.adopt.emit)
        self.revert_button.clicked.connect(self.revert.emit)
        row = QHBoxLayout(self)
        row.addWidget(self.text, 1)
        row.addWidget(self.adopt_button)
        row.addWidget(self.revert_button)
        self.hide()

    def show_drift(self, drift) -> None:
        self.text.setText(
            f"Room light changed: the white tile moved ΔE*ab {drift.delta_E:.2f} from the reference room "
            f"(threshold {drift.threshold:g}; {drift.lux_before:.3g} → {drift.lux_now:.3g} lx). "
            "The review is solved and predicted under the new reading."
        )
        self.show()


class RoomLight:
    """The room the review is solved under: the reference (the scene's, or the last adopted reading)
    and the latest reading. ``notify(text)`` gets what to say on the status bar."""

    def __init__(self, model, banner: RoomBanner, notify=lambda text: None):
        self.model, self.banner, self.notify = model, banner, notify
        self.reference_station = None
        self.reference = None
        self.latest = None  # (AmbientResult, reflectance, threshold) of the reading in use
        self.drift = None
        banner.adopt.connect(self.adopt)
        banner.revert.connect(self.revert)
        model.events.station.connect(self._on_station)
        if model.station is not None:
            self._on_station(model.station)

    def _on_station(self, station) -> None:
        self.reference_station = station
        self.reference = None  # the scene's own room light until a reading is adopted (read when first needed)
        self.latest, self.drift = None, None
        self.banner.hide()

    def apply(self, result, reflectance, threshold: float = DRIFT_THRESHOLD, scene_source=None) -> None:
        """Solve under a new reading; raise the banner when it drifted past ``threshold`` from the reference.

        ``scene_source``: the scene the reading was taken for; a reading for another scene (one opened
        while it was read) is not applied."""
        from colorstation.measure.ambient import room_drift

        if self.reference_station is None or (
            scene_source is not None and self.reference_station.scene.source != scene_source
        ):
            self.notify(f"the room light was read for another scene; it stays in {result.path.parent}")
            return
        scene = self.reference_station.scene
        if self.reference is None:
            self.reference = scene.ambient.irradiance
        self.latest = (result, np.asarray(reflectance), float(threshold))
        self.drift = room_drift(
            self.reference, result.irradiance, reflectance, scene.white.XYZ_n, threshold, scene.observer
        )
        self.model.set_room(self.reference_station.under_room(result.irradiance))
        if self.drift.drifted:
            self.banner.show_drift(self.drift)
        else:
            self.banner.hide()
        self.notify(self.drift.describe())

    def adopt(self) -> None:
        """The latest reading becomes the reference; say which line puts it in the scene."""
        from colorstation.measure.ambient import scene_line

        if self.latest is None:
            return
        result = self.latest[0]
        self.reference_station = self.model.station
        self.reference = result.irradiance
        self.banner.hide()
        self.notify(f"adopted the new room light; to keep it, put {scene_line(result.path.resolve())} in the scene")

    def revert(self) -> None:
        """Solve under the reference room again (the reading stays in its session directory)."""
        self.model.set_room(self.reference_station)
        self.latest, self.drift = None, None
        self.banner.hide()
        self.notify("back to the reference room light")
