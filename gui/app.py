"""The main window: wiring of model, workers, pose feeds, views and outputs; ``main()``.

Data flow: a control or a pose feed changes the :class:`StationModel`; the model
announces ``request(projector)``; the window submits a preview job, a split job
(the pair at the preview scale, while the split is on) and a full-resolution
job to their :class:`SolveThread` (latest wins); solved frames come back on the
UI thread and go through ``model.accept_frame`` to the views, the table and
the projector output windows.
"""

from __future__ import annotations

from pathlib import Path

from PyQt6.QtCore import Qt, QTimer
from PyQt6.QtGui import QAction, QActionGroup, QColor, QKeySequence, QPalette
from PyQt6.QtWidgets import (
    QApplication,
    QDockWidget,
    QFileDialog,
    QLabel,
    QMainWindow,
    QMessageBox,
    QScrollArea,
    QSplitter,
    QTabWidget,
    QVBoxLayout,
    QWidget,
)

from colorstation.errors import ColorstationError
from colorstation.instruments.models import MODELS
from gui.dialogs.ambient import RoomBanner, RoomLight, RoomLightDialog
from gui.model.pose_sources import PoseFeeds
from gui.model.review import KINDS, DisplaySettings, StationModel
from gui.outputs.windows import OutputsPanel
from gui.remote.bridge import RemoteBridge
from gui.remote.dialog import remote_dialog
from gui.views import make_scene_view
from gui.views.pose_panel import PosePanel
from gui.views.projector_table import ProjectorTable
from gui.views.projector_view import ProjectorPanel
from gui.views.review_panel import ReviewPanel
from gui.workers import SceneLoader, SolveThread, connect_workers, engine_split_solver

POSE_TICK_MS = 8  # pose feeds are polled at 125 Hz: a 60 Hz stream waits ≤ 8 ms here
SHORTCUTS = """\
Ctrl+O open scene · Ctrl+T open trajectory · Ctrl+Shift+S save screenshot · Ctrl+Q quit
[ / ] previous / next variant · Alt+B / Alt+N / Alt+C out of gamut black / nearest / clip · Alt+L reset lightness
Ctrl+1 / Ctrl+2 / Ctrl+3 appearance / drive / ΔE heat map · G out-of-gamut marks
F fit image · 1 image 1:1 · wheel zoom · drag pan · R reset 3D view
Space play / pause trajectory · F11 projector outputs full screen · Ctrl+P test pattern"""


class MainWindow(QMainWindow):
    """The station's main window. ``station_factory(path)`` builds the engine station
    (default :class:`colorstation.station.Station`); ``split_solver`` solves two
    projectors together (default ``colorstation.split.overlap.solve_overlapping``); tests pass fakes."""

    def __init__(self, station_factory=None, split_solver=None, parent=None):
        super().__init__(parent)
        self.station_factory = station_factory
        self.split_solver = split_solver
        self.model = StationModel()
        self.display = DisplaySettings()
        self.feeds = PoseFeeds(self.model)
        self.loader: SceneLoader | None = None
        self.workers = {kind: SolveThread(kind, self, split_solver) for kind in KINDS}
        connect_workers(self.model, self.workers)
        for worker in self.workers.values():
            worker.start()
        self.panels: dict[str, ProjectorPanel] = {}
        self.remote: RemoteBridge | None = None
        self.setWindowTitle("colorstation")
        self.resize(1600, 1000)
        self._build()
        self._build_menus()
        self.model.events.station.connect(self._on_station)
        self.model.events.variant.connect(lambda _: self._update_title())
        self.model.events.error.connect(lambda message: self.statusBar().showMessage(message, 8000))
        self.pose_timer = QTimer(self, interval=POSE_TICK_MS)
        self.pose_timer.timeout.connect(self.feeds.tick)
        self.pose_timer.start()

    # -- layout ------------------------------------------------------------------
    def _build(self) -> None:
        self.tabs = QTabWidget()
        self.tabs.setDocumentMode(True)
        self.tabs.currentChanged.connect(lambda _: self._update_solve_label())
        self.scene_view = make_scene_view(self.model, self.display)
        splitter = QSplitter(Qt.Orientation.Horizontal)
        splitter.addWidget(self.tabs)
        splitter.addWidget(self.scene_view)
        splitter.setSizes([700, 500])
        self.room_banner = RoomBanner()
        central = QWidget()
        stack = QVBoxLayout(central)
        stack.setContentsMargins(0, 0, 0, 0)
        stack.addWidget(self.room_banner)
        stack.addWidget(splitter, 1)
        self.setCentralWidget(central)
        self.room = RoomLight(self.model, self.room_banner, lambda text: self.statusBar().showMessage(text, 15000))

        self.review = ReviewPanel(self.model, self.display)
        self.pose_panel = PosePanel(self.model, self.feeds)
        controls = QWidget()
        column = QVBoxLayout(controls)
        column.setContentsMargins(0, 0, 0, 0)
        column.addWidget(self.review)
        column.addWidget(self.pose_panel)
        column.addStretch(1)
        scroll = QScrollArea()
        scroll.setWidget(controls)
        scroll.setWidgetResizable(True)
        scroll.setMinimumWidth(340)
        self._dock("Controls", scroll, Qt.DockWidgetArea.LeftDockWidgetArea)

        self.table = ProjectorTable(self.model)
        self.outputs = OutputsPanel(self.model)
        table_dock = self._dock("Projectors", self.table, Qt.DockWidgetArea.BottomDockWidgetArea)
        outputs_dock = self._dock("Projector outputs", self.outputs, Qt.DockWidgetArea.BottomDockWidgetArea)
        self.tabifyDockWidget(table_dock, outputs_dock)
        table_dock.raise_()

        self.solve_label = QLabel()
        self.scene_label = QLabel("no scene")
        self.remote_label = QLabel()
        self.remote_label.hide()
        self.statusBar().addPermanentWidget(self.remote_label)
        self.statusBar().addPermanentWidget(self.solve_label)
        self.statusBar().addPermanentWidget(self.scene_label)
        self.solve_timer = QTimer(self, interval=250)
        self.solve_timer.timeout.connect(self._update_solve_label)
        self.solve_timer.start()

    def _dock(self, title: str, widget: QWidget, area) -> QDockWidget:
        dock = QDockWidget(title, self)
        dock.setObjectName(title)
        dock.setWidget(widget)
        dock.setFeatures(
            QDockWidget.DockWidgetFeature.DockWidgetMovable | QDockWidget.DockWidgetFeature.DockWidgetFloatable
        )
        self.addDockWidget(area, dock)
        return dock

    def _action(self, menu, text: str, shortcut: str | None, slot, checkable=False, checked=False) -> QAction:
        action = QAction(text, self)
        if shortcut:
            action.setShortcut(QKeySequence(shortcut))
        action.setCheckable(checkable)
        action.setChecked(checked)
        action.triggered.connect(slot)
        menu.addAction(action)
        return action

    def _build_menus(self) -> None:
        bar = self.menuBar()
        file = bar.addMenu("&File")
        self._action(file, "&Open scene…", "Ctrl+O", self._open_scene_dialog)
        self._action(file, "Open &trajectory…", "Ctrl+T", self.pose_panel.open_dialog)
        self._action(file, "Save &screenshot…", "Ctrl+Shift+S", self._screenshot_dialog)
        file.addSeparator()
        self._action(file, "&Quit", "Ctrl+Q", self.close)
        review = bar.addMenu("&Review")
        self._action(review, "&Previous variant", "[", lambda: self.review.step_variant(-1))
        self._action(review, "&Next variant", "]", lambda: self.review.step_variant(+1))
        review.addSeparator()
        group = QActionGroup(self)
        for mode, key in (("black", "Alt+B"), ("nearest", "Alt+N"), ("clip", "Alt+C")):
            action = self._action(
                review,
                f"Out of gamut: {mode}",
                key,
                lambda _=False, m=mode: self.model.set_options(out_of_gamut=m),
                checkable=True,
                checked=self.model.options.out_of_gamut == mode,
            )
            group.addAction(action)
        self.model.events.options.connect(lambda o: self._check_out_of_gamut(group, o.out_of_gamut))
        self._action(
            review,
            "Reset &lightness (S_g = 1, A_g = 0)",
            "Alt+L",
            lambda: self.model.set_options(lightness_scale=1.0, lightness_offset=0.0),
        )
        view = bar.addMenu("&View")
        modes = QActionGroup(self)
        for i, (mode, text) in enumerate(
            (("appearance", "&Appearance"), ("drive", "&Drive RGB"), ("heatmap", "ΔE &heat map"))
        ):
            modes.addAction(
                self._action(
                    view,
                    text,
                    f"Ctrl+{i + 1}",
                    lambda _=False, m=mode: self.display.set_mode(m),
                    checkable=True,
                    checked=self.display.mode == mode,
                )
            )
        self.display.events.mode.connect(lambda m: modes.actions()[self.display.MODES.index(m)].setChecked(True))
        overlay = self._action(
            view,
            "Mark out-of-&gamut areas",
            "G",
            self.display.set_overlay,
            checkable=True,
            checked=self.display.overlay,
        )
        self.display.events.overlay.connect(overlay.setChecked)
        self._action(view, "&Fit image", None, self._fit_current)
        self._action(view, "&Reset 3D view", None, self.scene_view.reset_camera)
        view.addSeparator()
        self._action(view, "Tablet &remote…", None, lambda: remote_dialog(self))
        pose = bar.addMenu("&Pose")
        self._action(pose, "&Play / pause trajectory", "Space", self.pose_panel.toggle_play)
        self._action(pose, "&Suggest poses…", None, self._suggest_poses)
        projector = bar.addMenu("Pro&jector")
        self._action(projector, "&Outputs full screen", "F11", self.outputs.toggle_all)
        self._action(
            projector, "&Test pattern on all outputs", "Ctrl+P", self.outputs.set_test_pattern_all, checkable=True
        )
        self._action(projector, "&Measure LUT…", None, self._measure_lut)
        self._action(projector, "Measure &uniformity…", None, lambda: self._measure_lut("uniformity"))
        self._action(projector, "Uniformity re&port…", None, self._uniformity_report)
        self._action(projector, "&Validate ΔE…", None, self._validate)
        self._action(projector, "&Register…", None, self._register)
        self._action(projector, "Re-read room &light…", None, self._reread_room)
        help_menu = bar.addMenu("&Help")
        self._action(
            help_menu,
            "&Keyboard shortcuts",
            "F1",
            lambda: QMessageBox.information(self, "Keyboard shortcuts", SHORTCUTS),
        )

    @staticmethod
    def _check_out_of_gamut(group: QActionGroup, mode: str) -> None:
        for action in group.actions():
            action.setChecked(action.text().endswith(mode))

    def _fit_current(self) -> None:
        panel = self._current_panel()
        if panel is not None:
            panel.view.fit()

    # -- scene -------------------------------------------------------------------
    def open_scene(self, path, variant: str | None = None) -> None:
        """Load ``path`` off the UI thread; the window stays usable meanwhile."""
        if self.loader is not None and self.loader.isRunning():
            self.statusBar().showMessage("a scene is still loading", 4000)
            return
        self.statusBar().showMessage(f"loading {path} (ray caster, LUTs, kernels)…")
        self.scene_label.setText(f"loading {Path(path).name}…")
        split_solver = (self.split_solver or engine_split_solver()) if self.model.split else None
        self.loader = SceneLoader(path, self.model.options, variant, self.station_factory, split_solver, self)
        self.loader.loaded.connect(lambda station: self._on_loaded(station, variant))
        self.loader.failed.connect(self._on_load_failed)
        self.loader.start()

    def _on_loaded(self, station, variant) -> None:
        try:
            self.model.set_station(station, variant)
        except ColorstationError as exc:
            self._on_load_failed(str(exc))
            return
        notes = self.loader.warnings if self.loader is not None else []
        if notes:  # unknown keys and the like: the user should see them without a terminal
            more = f" (+{len(notes) - 1} more, see the terminal)" if len(notes) > 1 else ""
            self.statusBar().showMessage(f"loaded {station.scene.source} · warning: {notes[0]}{more}", 20000)
        else:
            self.statusBar().showMessage(f"loaded {station.scene.source}", 5000)

    def _on_load_failed(self, message: str) -> None:
        self.scene_label.setText("no scene" if self.model.scene is None else self.model.scene.source.name)
        self.model.report_error(f"cannot load the scene: {message}")

    def _on_station(self, station) -> None:
        for panel in self.panels.values():
            panel.detach()
            panel.deleteLater()
        self.tabs.clear()
        self.panels = {name: ProjectorPanel(self.model, self.display, name) for name in station.scene.projectors}
        for name, panel in self.panels.items():
            self.tabs.addTab(panel, name)
        self.scene_label.setText(f"{station.scene.name} · {Path(station.scene.source).name}")
        self._update_title()

    def _update_title(self) -> None:
        scene = self.model.scene
        title = "colorstation" if scene is None else f"colorstation — {scene.name} — {self.model.variant}"
        self.setWindowTitle(title)

    def _open_scene_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Open scene", "", "Scenes (*.toml);;All (*)")
        if path:
            self.open_scene(path)

    def _screenshot_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Save screenshot", "colorstation.png", "PNG (*.png)")
        if path:
            self.grab().save(path)

    def _measure_lut(self, kind: str = "lut") -> None:
        """The measurement dialog (LUT or uniformity) for the selected projector, shown on its screen."""
        from gui.dialogs.measure import MeasureSetup, MeasureWindow

        panel, scene = self._current_panel(), self.model.scene
        if panel is None or scene is None:
            self.statusBar().showMessage("open a scene first: the LUT is measured for its selected projector", 5000)
            return
        session = Path(scene.source).parent / f"{'uniformity' if kind == 'uniformity' else 'measure'}-{panel.name}"
        MeasureWindow(
            MeasureSetup(
                next(iter(MODELS)),
                str(session),
                grid=9,
                projector=panel.name,
                scene=str(scene.source),
                screen=self.outputs.rows[panel.name][0].currentIndex(),
                kind=kind,
            ),
            self,
        ).show()

    def _uniformity_report(self) -> None:
        """The uniformity report (grid of cells against the centre) of a chosen uniformity file."""
        from colorstation.errors import ColorstationError
        from gui.dialogs.uniformity import UniformityReportDialog

        path, _ = QFileDialog.getOpenFileName(self, "Uniformity file", "", "Uniformity (*.ti3);;All files (*)")
        if not path:
            return
        try:
            UniformityReportDialog(path, parent=self).show()
        except ColorstationError as exc:
            QMessageBox.warning(self, "Uniformity report", str(exc))

    def _validate(self) -> None:
        """The ΔE validation dialog for the current variant and the selected projector, aimed on its screen."""
        from gui.dialogs.validate import ValidateSetup, ValidateWindow, default_out

        panel, scene = self._current_panel(), self.model.scene
        if panel is None or scene is None:
            self.statusBar().showMessage("open a scene first: the selected projector is validated", 5000)
            return
        variant, options = self.model.variant, self.model.options
        # what the review shows: this pose (tracked or adjusted), these solve options, this station
        ValidateWindow(
            ValidateSetup(
                str(scene.source),
                variant,
                panel.name,
                default_out(str(scene.source), variant, panel.name),
                instrument=next(iter(MODELS)),
                out_of_gamut=options.out_of_gamut,
                screen=self.outputs.rows[panel.name][0].currentIndex(),
                pose=self.model.projectors[panel.name].pose,
                lightness=(options.lightness_scale, options.lightness_offset),
            ),
            station=self.model.station,
            parent=self,
        ).show()

    def _register(self) -> None:
        """Cross-hair registration of the selected projector on its own output (gui/dialogs/register.py)."""
        from gui.dialogs.register import RegisterWindow

        panel, scene = self._current_panel(), self.model.scene
        if panel is None or scene is None:
            self.statusBar().showMessage("open a scene first: the selected projector is registered", 5000)
            return
        try:
            window = RegisterWindow(
                scene,
                panel.name,
                self.model,
                screen=self.outputs.rows[panel.name][0].currentIndex(),
                body_pose=lambda name=panel.name: self._tracked_target(name),
                parent=self,
                scene_view=self.scene_view,
            )
        except ColorstationError as exc:
            self.model.report_error(f"cannot register: {exc}")
            return
        window.show()

    def _suggest_poses(self) -> None:
        """Where to put the selected projector (gui/dialogs/suggest.py: search, heat map, ghost frusta)."""
        from gui.dialogs.suggest import SuggestPosesDialog

        panel = self._current_panel()
        if panel is None or self.model.station is None:
            self.statusBar().showMessage("open a scene first: poses are suggested for the selected projector", 5000)
            return
        SuggestPosesDialog(self.model, panel.name, self.scene_view, parent=self).show()

    def _reread_room(self) -> None:
        """Measure the room light again (gui/dialogs/ambient.py); the review is solved under the reading."""
        if self.model.scene is None:
            self.statusBar().showMessage("open a scene first: its room light is re-read", 5000)
            return
        dialog = RoomLightDialog(self.model.scene, parent=self)
        source = self.model.scene.source
        dialog.read.connect(lambda result, tile, threshold: self.room.apply(result, tile, threshold, source))
        dialog.show()

    def _tracked_target(self, name: str):
        """The tracked target pose (scene units) of projector ``name``'s body now; None when not tracked or lost."""
        tracking, state = self.feeds.tracking, self.model.projectors.get(name)
        if tracking is None or state is None or state.tracked_body is None:
            return None
        sample = tracking.receiver.latest(state.tracked_body)
        if sample is None or tracking.receiver.is_lost(state.tracked_body):
            return None
        return tracking.mapping.target_pose(sample.body)

    # -- tablet remote -----------------------------------------------------------
    def start_remote(self, address: str, token: str | None = None, tls: bool = False) -> None:
        """Serve the tablet remote on ``address`` ("HOST:PORT", no host: the LAN address), the
        pairing token pinned to ``token`` (None: random), with TLS if ``tls``; raises
        :class:`gui.remote.server.RemoteError` (port in use, bad address, weak token)."""
        if self.remote is not None:
            self.remote.clients.disconnect(self._update_remote_label)
            self.remote.stop()
            self.remote = None
            self.remote_label.hide()
        self.remote = RemoteBridge(self.model, address, self, token=token, tls=tls)
        self.remote.clients.connect(self._update_remote_label)
        self._update_remote_label()
        self.remote_label.show()

    def _update_remote_label(self, *_) -> None:
        if self.remote is not None:  # a count queued by a server just stopped
            self.remote_label.setText(f"tablet remote {self.remote.address} · {self.remote.connected} connected")

    # -- solving -----------------------------------------------------------------
    def _current_panel(self) -> ProjectorPanel | None:
        return self.tabs.currentWidget()

    def _update_solve_label(self) -> None:
        panel = self._current_panel()
        if panel is None:
            return
        state = self.model.projectors[panel.name]
        parts = []
        for kind in KINDS:
            solved = state.frames.get(kind)
            if solved is not None:
                h, w = solved.frame.mask.shape
                parts.append(f"{kind} {w}×{h}: {solved.solve_ms:.0f} ms, {self.model.rate(panel.name, kind):.1f} fps")
        self.solve_label.setText(f"{panel.name} · " + " · ".join(parts) if parts else f"{panel.name} · solving…")

    # -- shutdown ----------------------------------------------------------------
    def shutdown(self) -> None:
        """Stop timers, feeds, workers and output windows (idempotent)."""
        self.pose_timer.stop()
        self.solve_timer.stop()
        self.pose_panel.timer.stop()
        self.table.timer.stop()
        self.feeds.close()
        if self.loader is not None:
            self.loader.wait()
        for worker in self.workers.values():
            worker.stop()
        self.outputs.close_windows()
        if self.remote is not None:
            self.remote.stop()

    def closeEvent(self, event) -> None:
        self.hide()  # gone at once: shutdown cancels a running split, waits for a single-projector solve
        self.shutdown()
        super().closeEvent(event)


def apply_theme(app: QApplication) -> None:
    """Fusion with a neutral dark-grey palette: no tinted UI next to colours under review."""
    app.setStyle("Fusion")
    palette = QPalette()
    grey = {
        QPalette.ColorRole.Window: 45,
        QPalette.ColorRole.Base: 32,
        QPalette.ColorRole.AlternateBase: 40,
        QPalette.ColorRole.Button: 52,
        QPalette.ColorRole.ToolTipBase: 60,
    }
    for role, level in grey.items():
        palette.setColor(role, QColor(level, level, level))
    for role in (
        QPalette.ColorRole.WindowText,
        QPalette.ColorRole.Text,
        QPalette.ColorRole.ButtonText,
        QPalette.ColorRole.ToolTipText,
    ):
        palette.setColor(role, QColor(220, 220, 220))
    palette.setColor(QPalette.ColorRole.Highlight, QColor(70, 110, 160))
    palette.setColor(QPalette.ColorRole.HighlightedText, QColor(255, 255, 255))
    palette.setColor(QPalette.ColorGroup.Disabled, QPalette.ColorRole.Text, QColor(120, 120, 120))
    palette.setColor(QPalette.ColorGroup.Disabled, QPalette.ColorRole.WindowText, QColor(120, 120, 120))
    palette.setColor(QPalette.ColorGroup.Disabled, QPalette.ColorRole.ButtonText, QColor(120, 120, 120))
    app.setPalette(palette)
