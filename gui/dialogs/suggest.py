"""Pose → Suggest poses…: where to put the selected projector (colorstation plan poses in the app).

The dialog searches the region (a region file, or a box around the
projector's current position aimed at the object's centre) with the engine's
search and scores (gui.model.planning), off the UI thread. It shows a heat
map of the score over positions at the projector's current height, here and
as a slice in the 3D view, the top five poses in a table and as ghost frusta
in the 3D view; clicking a row (or a heat-map cell) moves the projector's
pose there ("manual" source), and the live overlay then shows the result.
"""

from __future__ import annotations

import warnings

import numpy as np
from PyQt6.QtCore import QRectF, Qt, QThread, pyqtSignal
from PyQt6.QtGui import QColor, QPainter
from PyQt6.QtWidgets import (
    QDialog,
    QFileDialog,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QListWidget,
    QListWidgetItem,
    QPushButton,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from colorstation.errors import ColorstationError
from colorstation.plan.region import Region, load_region
from colorstation.plan.score import PoseScorer
from gui.model.planning import HEAT_CELLS, QUICK, height_axis, suggest_poses
from gui.views.plan_overlay import score_colour

COLUMNS = ("#", "Score", "Lit", "In gamut", "Position")
AROUND = 0.5
"""Half-size of the default region as a share of the object's bounding-box diagonal."""


def default_region(scene, projector: str) -> Region:
    """A box around the projector's current position, aimed at the object's centre."""
    vertices = scene.mesh.vertices
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    half = AROUND * float(np.linalg.norm(hi - lo))
    here = scene.projectors[projector].pose.position
    return Region(here - half, here + half, (lo + hi) / 2, source="around the current pose")


class SearchThread(QThread):
    """Runs ``job(progress, cancelled)`` and emits its result (or the error's text)."""

    done = pyqtSignal(object)
    failed = pyqtSignal(str)
    progress = pyqtSignal(str)

    def __init__(self, job, parent=None):
        super().__init__(parent)
        self.job = job

    def run(self) -> None:
        try:
            self.done.emit(self.job(self.progress.emit, self.isInterruptionRequested))
        except ColorstationError as exc:
            self.failed.emit(str(exc))


class HeatMap(QWidget):
    """The slice's scores as a grid of cells (rows: the second horizontal axis, far side up); a
    click emits the cell's position."""

    clicked = pyqtSignal(object)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setMinimumSize(260, 180)
        self.positions = self.scores = None
        self.cells = HEAT_CELLS
        self.marks: list[np.ndarray] = []

    def show_slice(self, positions, scores, cells, marks) -> None:
        self.positions, self.scores, self.cells, self.marks = positions, scores, cells, list(marks)
        self.update()

    def _cell_rect(self, i: int, j: int) -> QRectF:
        nx, ny = self.cells
        cw, ch = self.width() / nx, self.height() / ny
        return QRectF(i * cw, (ny - 1 - j) * ch, cw, ch)

    def paintEvent(self, event) -> None:
        p = QPainter(self)
        p.fillRect(self.rect(), QColor(30, 30, 34))
        if self.scores is None:
            p.setPen(QColor(160, 160, 160))
            p.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, "Search to see the score over positions")
            return
        nx, ny = self.cells
        for k, score in enumerate(self.scores):
            rect = self._cell_rect(k // ny, k % ny)
            p.fillRect(rect, score_colour(score))
            p.setPen(QColor(0, 0, 0))
            p.drawText(rect, Qt.AlignmentFlag.AlignCenter, "—" if not np.isfinite(score) else f"{score:.2f}")
        p.setPen(QColor(255, 255, 255))
        for mark in self.marks:  # the top poses' cells (their positions projected on the slice)
            k = int(np.argmin(np.linalg.norm(self.positions - mark, axis=1)))
            p.drawRect(self._cell_rect(k // ny, k % ny).adjusted(2, 2, -2, -2))

    def mousePressEvent(self, event) -> None:
        if self.positions is None:
            return
        nx, ny = self.cells
        i = min(nx - 1, int(event.position().x() / self.width() * nx))
        j = min(ny - 1, ny - 1 - int(event.position().y() / self.height() * ny))
        if np.isfinite(self.scores[i * ny + j]):
            self.clicked.emit(self.positions[i * ny + j])


class SuggestPosesDialog(QDialog):
    """Search where projector ``projector`` of ``model`` (StationModel) shows the variants best.

    ``scene_view`` (either 3D view) gets the overlay; ``settings`` and ``cells``
    size the search and the heat map (tests make them small).
    """

    searched = pyqtSignal()

    def __init__(self, model, projector: str, scene_view=None, parent=None, settings=QUICK, cells=HEAT_CELLS):
        super().__init__(parent)
        self.setWindowTitle(f"Suggest poses — {projector}")
        self.model, self.projector, self.scene_view = model, projector, scene_view
        self.settings, self.cells = settings, cells
        self.suggestion, self.thread, self.scorer = None, None, None
        self.region_edit = QLineEdit(placeholderText="region TOML (empty: a box around the current pose)")
        browse = QPushButton("Browse…", clicked=self._browse)
        self.variants = QListWidget()
        for name in model.scene.variants:
            item = QListWidgetItem(name)
            item.setFlags(item.flags() | Qt.ItemFlag.ItemIsUserCheckable)
            item.setCheckState(Qt.CheckState.Checked if name == model.variant else Qt.CheckState.Unchecked)
            self.variants.addItem(item)
        self.variants.setMaximumHeight(90)
        self.search_button = QPushButton("Search", clicked=self.search)
        self.status = QLabel("")
        self.status.setWordWrap(True)
        self.heat = HeatMap()
        self.heat.clicked.connect(self.move_to_position)
        self.table = QTableWidget(0, len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.cellClicked.connect(lambda row, _col: self.apply(row))
        top = QHBoxLayout()
        top.addWidget(self.region_edit, 1)
        top.addWidget(browse)
        layout = QVBoxLayout(self)
        layout.addLayout(top)
        layout.addWidget(QLabel("Variants (equally weighted):"))
        layout.addWidget(self.variants)
        layout.addWidget(self.search_button)
        layout.addWidget(self.status)
        layout.addWidget(QLabel("Score over positions at the projector's height (click: move there):"))
        layout.addWidget(self.heat, 1)
        layout.addWidget(QLabel("Top five (click a row: move the projector there):"))
        layout.addWidget(self.table)
        self.resize(560, 640)

    def _browse(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Region file", "", "Region (*.toml)")
        if path:
            self.region_edit.setText(path)

    def chosen_variants(self) -> list[str]:
        items = [self.variants.item(i) for i in range(self.variants.count())]
        return [it.text() for it in items if it.checkState() == Qt.CheckState.Checked]

    def region(self) -> Region:
        path = self.region_edit.text().strip()
        if not path:
            return default_region(self.model.scene, self.projector)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            region = load_region(path)
        if caught:
            self.status.setText("; ".join(str(w.message) for w in caught))
        return region

    def search(self) -> None:
        """Start the search off the UI thread (ignored while one runs)."""
        if self.thread is not None and self.thread.isRunning():
            return
        variants = self.chosen_variants()
        try:
            if not variants:
                raise ColorstationError("no variant chosen", expected="at least one checked variant")
            region = self.region()
            self.scorer = PoseScorer(self.model.station, [self.projector], variants, region.aim, self.model.options)
        except ColorstationError as exc:
            self.status.setText(f"cannot search: {exc}")
            return
        here = self.model.projectors[self.projector].pose.position
        height = float(here[height_axis(self.scorer.up)])
        scorer, settings, cells = self.scorer, self.settings, self.cells
        self.thread = SearchThread(
            lambda progress, cancelled: suggest_poses(
                scorer, region, height, settings, cells, {self.projector: here}, progress, cancelled
            ),
            self,
        )
        self.thread.progress.connect(self.status.setText)
        self.thread.done.connect(self._on_done)
        self.thread.failed.connect(lambda text: (self.status.setText(f"search failed: {text}"), self.searched.emit()))
        self.search_button.setEnabled(False)
        self.status.setText("searching…")
        self.thread.start()

    def _on_done(self, suggestion) -> None:
        self.suggestion = suggestion
        self.search_button.setEnabled(True)
        self.table.setRowCount(len(suggestion.top))
        for row, r in enumerate(suggestion.top):
            position = r.poses[self.projector].position
            values = (row + 1, f"{r.score:.3f}", f"{r.lit:.3f}", f"{r.in_gamut:.3f}", np.round(position, 3).tolist())
            for col, value in enumerate(values):
                self.table.setItem(row, col, QTableWidgetItem(str(value)))
        overlay = suggestion.overlay
        marks = [pose.position for pose in overlay.ghosts]
        self.heat.show_slice(overlay.heat_positions, overlay.heat_scores, self.cells, marks)
        if self.scene_view is not None:
            self.scene_view.plan_overlay = overlay
            self.scene_view.update()
        self.status.setText(
            f"{suggestion.evaluations} poses scored; best {suggestion.top[0].score:.3f} "
            f"(slice at height {suggestion.height:.2f})"
        )
        self.searched.emit()

    def apply(self, row: int) -> None:
        """Move the projector to the ``row``-th suggestion."""
        if self.suggestion is not None and 0 <= row < len(self.suggestion.top):
            self._move(self.suggestion.top[row].poses[self.projector])

    def move_to_position(self, position) -> None:
        """Move the projector to ``position`` (3,), aimed as the search aims."""
        if self.scorer is not None:
            self._move(self.scorer.pose(position))

    def _move(self, pose) -> None:
        self.model.set_source(self.projector, "manual")
        self.model.set_pose(self.projector, pose, "manual")
        self.status.setText(f"{self.projector} moved to {np.round(pose.position, 3).tolist()}")

    def done(self, result: int) -> None:  # closing: stop the search, take the overlay off the 3D view
        if self.thread is not None and self.thread.isRunning():
            self.thread.requestInterruption()
            self.thread.wait()
        if self.scene_view is not None:
            self.scene_view.plan_overlay = None
            self.scene_view.update()
        super().done(result)
