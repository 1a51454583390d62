"""The main window: wiring of model, workers, pose feeds, views and outputs.

Data flow: a control or a pose feed changes the :class:`StationModel`; the model
announces ``request(projector)``; the window submits a preview job, a split job
(the pair at the preview scale, while the split is on) and a full-resolution
job to their :class:`SolveThread` (latest wins); solved frames come back on the
UI thread and go through ``model.accept_frame`` to the views, the table and
the projector output windows.
"""

from __future__ import annotations

from pathlib import Path

from PyQt6.QtCore import QTimer
from PyQt6.QtWidgets import QMainWindow

from colorstation.errors import ColorstationError
from gui.model.pose_sources import PoseFeeds
from gui.model.review import KINDS, DisplaySettings, StationModel
from gui.remote.bridge import RemoteBridge
from gui.views.projector_view import ProjectorPanel
from gui.window.layout import LayoutMixin
from gui.window.menus import MenusMixin
from gui.workers import SceneLoader, SolveThread, connect_workers, engine_split_solver

POSE_TICK_MS = 8  # pose feeds are polled at 125 Hz: a 60 Hz stream waits ≤ 8 ms here


class MainWindow(LayoutMixin, MenusMixin, QMainWindow):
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
