"""Pose controls per projector: scene pose, manual nudge, trajectory playback, live tracking."""

from __future__ import annotations

import time
from pathlib import Path

from PyQt6.QtCore import Qt, QTimer
from PyQt6.QtWidgets import (
    QButtonGroup,
    QCheckBox,
    QComboBox,
    QFileDialog,
    QFormLayout,
    QGridLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QRadioButton,
    QSizePolicy,
    QSlider,
    QStackedWidget,
    QVBoxLayout,
    QWidget,
)

from colorstation.errors import ColorstationError
from gui.model.review import POSE_SOURCES
from gui.views import spin_box

SOURCE_LABELS = {"scene": "Scene", "manual": "Manual", "trajectory": "Trajectory", "tracking": "Live tracking"}
DEFAULT_LISTEN = "0.0.0.0:5000"


class PosePanel(QWidget):
    """Binds :class:`gui.model.pose_sources.PoseFeeds` and the model's pose sources to widgets."""

    def __init__(self, model, feeds, parent=None):
        super().__init__(parent)
        self.model, self.feeds = model, feeds
        self._player_names: dict[str, str] = {}  # projector → "file · n poses"
        self.projector = QComboBox()
        self.sources = QButtonGroup(self)
        row = QHBoxLayout()
        for i, key in enumerate(POSE_SOURCES):
            button = QRadioButton(SOURCE_LABELS[key])
            self.sources.addButton(button, i)
            row.addWidget(button)
        self.stack = QStackedWidget()
        self.stack.addWidget(QLabel("The pose stored in the scene file."))
        self.stack.addWidget(self._manual_page())
        self.stack.addWidget(self._trajectory_page())
        self.stack.addWidget(self._tracking_page())
        self.pose_label = QLabel()
        self.pose_label.setWordWrap(True)
        box = QGroupBox("Pose")
        layout = QVBoxLayout(box)
        form = QFormLayout()
        form.addRow("Projector", self.projector)
        layout.addLayout(form)
        layout.addLayout(row)
        layout.addWidget(self.stack)
        layout.addWidget(self.pose_label)
        outer = QVBoxLayout(self)
        outer.setContentsMargins(4, 4, 4, 4)
        outer.addWidget(box)
        self.timer = QTimer(self, interval=100)  # status texts and the playback slider
        self.timer.timeout.connect(self.refresh_status)
        self.timer.start()

        self.projector.currentTextChanged.connect(lambda _: self._show_projector())
        self.sources.idClicked.connect(self._source_chosen)
        model.events.station.connect(self._on_station)
        model.events.source.connect(lambda name: self._show_projector())
        model.events.pose.connect(self._on_pose)
        self.setEnabled(False)

    # -- pages -------------------------------------------------------------------
    def _manual_page(self) -> QWidget:
        page = QWidget()
        grid = QGridLayout(page)
        self.translation = [spin_box(-10, 10, 0.005, 3, suffix=" m") for _ in range(3)]
        self.angles = [spin_box(-60, 60, 0.5, 1, suffix=" °") for _ in range(3)]
        for i, (axis, box) in enumerate(zip("xyz", self.translation)):
            grid.addWidget(QLabel(f"Δ{axis}"), 0, 2 * i)
            grid.addWidget(box, 0, 2 * i + 1)
            box.valueChanged.connect(self._manual_changed)
        for i, (name, box) in enumerate(zip(("Pan", "Tilt", "Roll"), self.angles)):
            grid.addWidget(QLabel(name), 1, 2 * i)
            grid.addWidget(box, 1, 2 * i + 1)
            box.valueChanged.connect(self._manual_changed)
        reset = QPushButton("Back to scene pose")
        reset.clicked.connect(self._manual_reset)
        grid.addWidget(reset, 2, 0, 1, 6)
        return page

    def _trajectory_page(self) -> QWidget:
        page = QWidget()
        grid = QGridLayout(page)
        self.open_button = QPushButton("Open…")
        self.open_button.setToolTip("A JSON Lines trajectory of projector poses (scene units)")
        self.file_label = QLabel("no trajectory")
        self.play_button = QPushButton("Play")
        self.play_button.setToolTip("Play / pause (Space)")
        self.play_button.setEnabled(False)
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setEnabled(False)
        self.time_label = QLabel("0.00 s")
        self.loop = QCheckBox("Loop")
        self.loop.setChecked(True)
        grid.addWidget(self.open_button, 0, 0)
        grid.addWidget(self.file_label, 0, 1, 1, 3)
        grid.addWidget(self.play_button, 1, 0)
        grid.addWidget(self.slider, 1, 1, 1, 2)
        grid.addWidget(self.time_label, 1, 3)
        grid.addWidget(self.loop, 2, 0)
        self.open_button.clicked.connect(self.open_dialog)
        self.play_button.clicked.connect(self.toggle_play)
        self.slider.sliderMoved.connect(self._seek)
        self.loop.toggled.connect(self._loop_toggled)
        return page

    def _tracking_page(self) -> QWidget:
        page = QWidget()
        form = QFormLayout(page)
        self.address = QLineEdit(DEFAULT_LISTEN)
        self.address.setToolTip("UDP address the DTrack2 controller sends to (HOST:PORT)")
        self.listen_button = QPushButton("Listen")
        self.lost_after = spin_box(20, 5000, 10, 0, suffix=" ms")
        self.lost_after.setValue(250)
        self.lost_after.setToolTip("A pose older than this marks the projector 'tracking lost' and freezes its image")
        self.tracking_label = QLabel("not listening")
        self.tracking_label.setWordWrap(True)
        row = QHBoxLayout()
        row.addWidget(self.address)
        row.addWidget(self.listen_button)
        form.addRow("DTrack2 UDP", row)
        form.addRow("Lost after", self.lost_after)
        form.addRow(self.tracking_label)
        self.listen_button.clicked.connect(self._toggle_listen)
        self.lost_after.valueChanged.connect(self._lost_after_changed)
        return page

    # -- model → widgets ---------------------------------------------------------
    def _on_station(self, station) -> None:
        self.projector.blockSignals(True)
        self.projector.clear()
        self.projector.addItems(list(station.scene.projectors))
        self.projector.blockSignals(False)
        unit = "m" if station.scene.units_scale == 1 else "mm"
        step = 0.005 if unit == "m" else 5.0
        for box in self.translation:
            box.setSuffix(f" {unit}")
            box.setRange(-10 / station.scene.units_scale, 10 / station.scene.units_scale)
            box.setSingleStep(step)
        self._player_names.clear()
        self.listen_button.setText("Listen")
        self.tracking_label.setText("not listening")
        self.setEnabled(True)
        self._show_projector()

    def current(self) -> str | None:
        name = self.projector.currentText()
        return name if name in self.model.projectors else None

    def _show_projector(self) -> None:
        name = self.current()
        if name is None:
            return
        state = self.model.projectors[name]
        index = POSE_SOURCES.index(state.source)
        self.sources.button(index).setChecked(True)
        self.sources.button(POSE_SOURCES.index("tracking")).setEnabled(state.tracked_body is not None)
        self.stack.setCurrentIndex(index)
        for i in range(self.stack.count()):  # the stack takes the height of the page shown
            policy = QSizePolicy.Policy.Preferred if i == index else QSizePolicy.Policy.Ignored
            self.stack.widget(i).setSizePolicy(policy, policy)
        self.stack.adjustSize()
        translation, angles = self.feeds.manual_offsets.get(name, ((0.0,) * 3, (0.0,) * 3))
        for box, value in zip(self.translation + self.angles, translation + angles):
            box.blockSignals(True)
            box.setValue(value)
            box.blockSignals(False)
        player = self.feeds.players.get(name)
        self.play_button.setEnabled(player is not None)
        self.slider.setEnabled(player is not None)
        self.file_label.setText("no trajectory" if player is None else self._player_names.get(name, ""))
        self._on_pose(name)

    def _on_pose(self, name: str) -> None:
        if name != self.current():
            return
        pose = self.model.projectors[name].pose
        x, y, z = pose.position
        d = pose.rotation[:, 2]
        self.pose_label.setText(f"position {x:.3f} {y:.3f} {z:.3f} · looking {d[0]:+.2f} {d[1]:+.2f} {d[2]:+.2f}")

    def refresh_status(self) -> None:
        name = self.current()
        player = self.feeds.players.get(name) if name else None
        if player is not None:
            self.play_button.setText("Pause" if player.playing else "Play")
            self.slider.setRange(0, int(player.duration * 1000))
            if not self.slider.isSliderDown():
                self.slider.setValue(int(player.position * 1000))
            self.time_label.setText(f"{player.position:.2f} / {player.duration:.2f} s")
        tracking = self.feeds.tracking
        if tracking is None:
            return
        now = time.monotonic()
        lines = []
        for proj, track in tracking.current(now).items():
            if track is None:
                lines.append(f"{proj}: waiting for body {tracking.mapping.offsets[proj][0]}")
            else:
                age = (now - track.received) * 1e3
                state = "LOST" if track.lost else "tracked"
                lines.append(
                    f"{proj}: {state} · body {track.body} · quality {track.quality:.2f} · "
                    f"frame {track.frame} · {age:.0f} ms old"
                )
        host, port = tracking.address
        self.tracking_label.setText(f"listening on {host}:{port}\n" + "\n".join(lines))

    # -- widgets → model ---------------------------------------------------------
    def _error(self, exc: ColorstationError) -> None:
        self.model.report_error(str(exc))

    def _source_chosen(self, index: int) -> None:
        name = self.current()
        if name is None:
            return
        source = POSE_SOURCES[index]
        try:
            self.model.set_source(name, source)
        except ColorstationError as exc:
            self._error(exc)
            self._show_projector()
            return
        if source == "manual":
            self._manual_changed()
        self.feeds.tick()

    def _manual_changed(self, *_) -> None:
        name = self.current()
        if name is not None and self.model.projectors[name].source == "manual":
            self.feeds.manual(name, [b.value() for b in self.translation], [b.value() for b in self.angles])

    def _manual_reset(self) -> None:
        for box in self.translation + self.angles:
            box.blockSignals(True)
            box.setValue(0.0)
            box.blockSignals(False)
        self._manual_changed()

    def open_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Open trajectory", "", "Trajectories (*.jsonl *.json);;All (*)")
        if path:
            self.load_trajectory(path)

    def load_trajectory(self, path) -> None:
        """Load a trajectory for the current projector and switch it to trajectory playback."""
        name = self.current()
        if name is None:
            return
        try:
            player = self.feeds.load_trajectory(name, path)
        except ColorstationError as exc:
            self._error(exc)
            return
        player.loop = self.loop.isChecked()
        self._player_names[name] = f"{Path(path).name} · {len(player.samples)} poses"
        self.model.set_source(name, "trajectory")
        self._show_projector()
        self.feeds.tick()

    def toggle_play(self) -> None:
        name = self.current()
        player = self.feeds.players.get(name) if name else None
        if player is None:
            return
        now = time.monotonic()
        if player.playing:
            player.pause(now)
        else:
            player.play(now)
        if self.model.projectors[name].source != "trajectory":
            self.model.set_source(name, "trajectory")
        self.refresh_status()

    def _seek(self, value: int) -> None:
        name = self.current()
        player = self.feeds.players.get(name) if name else None
        if player is not None:
            player.seek(value / 1000, time.monotonic())
            self.feeds.tick()

    def _loop_toggled(self, on: bool) -> None:
        for player in self.feeds.players.values():
            player.loop = on

    def _toggle_listen(self) -> None:
        if self.feeds.tracking is not None:
            self.feeds.disconnect_tracking()
            self.listen_button.setText("Listen")
            self.tracking_label.setText("not listening")
            return
        try:
            self.feeds.connect_tracking(self.address.text().strip(), self.lost_after.value() / 1000)
        except ColorstationError as exc:
            self._error(exc)
            return
        self.listen_button.setText("Stop")
        self.refresh_status()

    def _lost_after_changed(self, ms: float) -> None:
        if self.feeds.tracking is not None:
            self.feeds.tracking.lost_after = ms / 1000
