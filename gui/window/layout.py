"""The main window's layout: the projector tabs and the 3D view, the docks, the status bar; the theme.

:class:`LayoutMixin` is part of :class:`gui.app.MainWindow`; it expects the window's
``model``, ``display`` (DisplaySettings) and ``feeds`` (PoseFeeds) to exist when
``_build()`` runs.
"""

from __future__ import annotations

from PyQt6.QtCore import Qt, QTimer
from PyQt6.QtGui import QColor, QPalette
from PyQt6.QtWidgets import QApplication, QDockWidget, QLabel, QScrollArea, QSplitter, QTabWidget, QVBoxLayout, QWidget

from gui.dialogs.ambient import RoomBanner, RoomLight
from gui.model.review import KINDS
from gui.outputs.windows import OutputsPanel
from gui.views import make_scene_view
from gui.views.pose_panel import PosePanel
from gui.views.projector_table import ProjectorTable
from gui.views.projector_view import ProjectorPanel
from gui.views.review_panel import ReviewPanel


class LayoutMixin:
    """The widgets of the main window and the solve times in its status bar."""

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

    def _fit_current(self) -> None:
        panel = self._current_panel()
        if panel is not None:
            panel.view.fit()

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
                moving = " (moving)" if solved.job.moving else ""
                rate = self.model.rate(panel.name, kind)
                parts.append(f"{kind}{moving} {w}×{h}: {solved.solve_ms:.0f} ms, {rate:.1f} fps")
        self.solve_label.setText(f"{panel.name} · " + " · ".join(parts) if parts else f"{panel.name} · solving…")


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
