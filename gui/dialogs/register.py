"""Projector → Register…: cross-hair registration on the projector's own output.

The projector shows a cross-hair, predistorted with the current lens (its
arms are straight on the object), at the pixel where the current lens and
pose put the selected fiducial of the scene's ``[fiducials]``. The operator
moves it onto the fiducial with the mouse (on the output window) or the
arrow keys (Shift: 0.1 px) and places it (Enter). After each placement the
fit, every point's residual and the likely misplaced point update
(gui.model.registration). *Check mode* marks where the fit puts the
fiducials not placed, so the residual shows on the object (paper Table 2).
*Apply* writes the pose (and lens) files and puts the pose into the scene's
pose file and the review.
"""

from __future__ import annotations

import numpy as np
from PyQt6.QtCore import QPointF, Qt, pyqtSignal
from PyQt6.QtGui import QColor, QGuiApplication, QPainter, QPen, QPolygonF
from PyQt6.QtWidgets import (
    QCheckBox,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from colorstation.errors import ColorstationError
from gui.model.registration import FINE_STEP_PX, STEP_PX, RegistrationSession
from gui.outputs.fullscreen import FullScreenWindow

ARROWS = {Qt.Key.Key_Left: (-1, 0), Qt.Key.Key_Right: (1, 0), Qt.Key.Key_Up: (0, -1), Qt.Key.Key_Down: (0, 1)}
COLUMNS = ("Fiducial", "u", "v", "Residual px", "Status")


class CrosshairWindow(FullScreenWindow):
    """The projector's full-screen output during registration: cross-hair, placed points, check markers."""

    moved = pyqtSignal()
    key = pyqtSignal(object)

    def __init__(self, session: RegistrationSession):
        super().__init__(f"colorstation — register {session.projector}")
        self.session = session
        self.check_mode = False
        self.setCursor(Qt.CursorShape.CrossCursor)
        self.resize(session.guess.width, session.guess.height)

    def paintEvent(self, event) -> None:
        s = self.session
        p = QPainter(self)
        p.fillRect(self.rect(), QColor("black"))
        scale = 1.0 / self.devicePixelRatioF()  # one projector pixel per device pixel
        p.scale(scale, scale)
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        p.setPen(QPen(QColor(90, 90, 90), 0))
        for name, uv in s.placed.items():
            if name != s.current_name:
                p.drawEllipse(QPointF(*uv), 3, 3)
        if self.check_mode:
            p.setPen(QPen(QColor(0, 220, 0), 0))
            for name, uv in s.check_markers():
                p.drawEllipse(QPointF(*uv), 6, 6)
                p.drawPoint(QPointF(*uv))
                p.drawText(QPointF(uv[0] + 9, uv[1] - 9), name)
        p.setPen(QPen(QColor("white"), 0))
        for arm in s.crosshair_lines():
            p.drawPolyline(QPolygonF([QPointF(*q) for q in arm]))
        p.end()

    def _device_uv(self, event) -> np.ndarray:
        pos = event.position()
        dpr = self.devicePixelRatioF()
        return np.array([pos.x() * dpr, pos.y() * dpr])

    def mousePressEvent(self, event) -> None:
        self.session.set_crosshair(self._device_uv(event))
        self.moved.emit()

    def mouseMoveEvent(self, event) -> None:
        if event.buttons() & Qt.MouseButton.LeftButton:
            self.mousePressEvent(event)

    def keyPressEvent(self, event) -> None:
        if event.key() == Qt.Key.Key_Escape:
            self.hide()
        else:
            self.key.emit(event)


class RegisterWindow(QWidget):
    """The registration dialog for one projector of ``scene``; ``model`` (a StationModel) receives the pose on
    Apply; ``body_pose()`` (optional) gives the tracked target's pose now, or None, for eq. 1; with
    ``scene_view`` (the 3D view) *Pick on 3D view* adds a fiducial where the operator clicks on the mesh."""

    def __init__(
        self,
        scene,
        projector: str,
        model=None,
        screen: int | None = None,
        body_pose=None,
        parent=None,
        scene_view=None,
    ):
        pose = None if model is None else model.projectors[projector].pose
        session = RegistrationSession(scene, projector, pose)  # refuses before any widget exists
        super().__init__(parent, Qt.WindowType.Window)
        self.setWindowTitle(f"Register projector {projector}")
        self.session = session
        self.model, self.screen_index, self.body_pose = model, screen, body_pose
        self.output = CrosshairWindow(self.session)
        self.output.moved.connect(self._refresh)
        self.output.key.connect(self.keyPressEvent)

        self.table = QTableWidget(len(self.session.names), len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.setEditTriggers(QTableWidget.EditTrigger.NoEditTriggers)
        self.table.setSelectionBehavior(QTableWidget.SelectionBehavior.SelectRows)
        self.table.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        self.table.cellClicked.connect(lambda row, _: self._select(row))
        self.position = QLabel()
        self.summary = QLabel()
        self.warning = QLabel()
        self.warning.setStyleSheet("color: #e05050; font-weight: bold")
        self.warning.setWordWrap(True)
        self.status = QLabel()
        self.status.setWordWrap(True)
        self.status.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.solve = QCheckBox("Solve lens (fx, fy, cx, cy, distortion)")
        self.solve.toggled.connect(self._solve_toggled)
        self.check = QCheckBox("Check mode: mark the fiducials not placed")
        self.check.toggled.connect(self._check_toggled)
        self.show_button = QPushButton("Show on projector")
        self.show_button.setCheckable(True)
        self.show_button.toggled.connect(self.show_output)
        self.place_button = QPushButton("Place (Enter)")
        self.place_button.clicked.connect(self.place)
        self.unplace_button = QPushButton("Remove placement")
        self.unplace_button.clicked.connect(self.unplace)
        self.apply_button = QPushButton("Apply")
        self.apply_button.clicked.connect(self.apply)
        self.scene_view = scene_view
        self.pick_button = QPushButton("Pick on 3D view")
        self.pick_button.setCheckable(True)
        self.pick_button.setToolTip("click on the mock-up in the 3D view: the point becomes a new fiducial")
        self.pick_button.setEnabled(scene_view is not None)
        self.pick_button.toggled.connect(self._pick_toggled)
        if scene_view is not None:
            scene_view.picked.connect(self.add_picked)
        for b in (
            self.pick_button,
            self.show_button,
            self.place_button,
            self.unplace_button,
            self.apply_button,
            self.solve,
            self.check,
        ):
            b.setFocusPolicy(Qt.FocusPolicy.NoFocus)  # the arrow keys move the cross-hair, not the focus

        buttons = QHBoxLayout()
        for b in (self.pick_button, self.show_button, self.place_button, self.unplace_button, self.apply_button):
            buttons.addWidget(b)
        layout = QVBoxLayout(self)
        layout.addWidget(
            QLabel(
                "Move the cross-hair onto the fiducial: mouse on the projector's image, arrow keys 1 px, Shift 0.1 px."
            )
        )
        layout.addWidget(self.table)
        layout.addWidget(self.position)
        layout.addWidget(self.summary)
        layout.addWidget(self.warning)
        layout.addWidget(self.solve)
        layout.addWidget(self.check)
        layout.addLayout(buttons)
        layout.addWidget(self.status)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self._refresh()

    # -- actions ---------------------------------------------------------------------
    def keyPressEvent(self, event) -> None:
        if event.key() in ARROWS:
            step = FINE_STEP_PX if event.modifiers() & Qt.KeyboardModifier.ShiftModifier else STEP_PX
            du, dv = ARROWS[event.key()]
            self.session.move(du * step, dv * step)
            self._refresh()
        elif event.key() in (Qt.Key.Key_Return, Qt.Key.Key_Enter):
            self.place()
        else:
            super().keyPressEvent(event)

    def place(self) -> None:
        self.session.place()
        self._refresh()

    def unplace(self) -> None:
        self.session.unplace(self.session.current_name)
        self.session.select(self.session.current)
        self._refresh()

    def _pick_toggled(self, on: bool) -> None:
        self.scene_view.picking = on
        if on:
            self.status.setText("click on the mock-up in the 3D view to add a fiducial there")

    def add_picked(self, point) -> str | None:
        """Add the point (3,) picked in the 3D view as a fiducial (while picking is on); returns its name."""
        if not self.pick_button.isChecked():
            return None
        name = self.session.add_fiducial(point)
        self.table.setRowCount(len(self.session.names))
        x, y, z = point
        self.status.setText(f"{name} picked at x {x:.4f}, y {y:.4f}, z {z:.4f}: move the cross-hair onto it")
        self._refresh()
        return name

    def _select(self, row: int) -> None:
        self.session.select(row)
        self._refresh()

    def _solve_toggled(self, on: bool) -> None:
        self.session.set_solve_intrinsics(on)
        self._refresh()

    def _check_toggled(self, on: bool) -> None:
        self.output.check_mode = on
        self.output.update()

    def show_output(self, on: bool) -> None:
        if not on:
            self.output.hide()
            return
        screens = QGuiApplication.screens()
        index = len(screens) - 1 if self.screen_index is None else self.screen_index
        self.output.show_on(screens[max(0, min(index, len(screens) - 1))])

    def apply(self) -> None:
        """Write the files; the review takes the pose at once (the lens needs the scene edited: shown)."""
        body = None if self.body_pose is None else self.body_pose()
        try:
            paths = self.session.apply(body_pose=body)
        except (ColorstationError, OSError) as exc:
            self.status.setText(f"not applied: {exc}")
            return
        fit = self.session.result.fit
        if self.model is not None:
            state = self.model.projectors[self.session.projector]
            state.scene_pose = fit.poses[0]
            self.model.set_pose(self.session.projector, fit.poses[0], "scene")
        lines = [f"written: {', '.join(str(p) for p in paths.values())}"]
        if body is not None:
            lines.append(
                f"tracking: target → projector (eq. 1) written; set projectors.{self.session.projector}"
                ".tracking.target_to_projector to it"
            )
        if self.session.solve_intrinsics and "scene lens" not in paths:
            i = fit.intrinsics
            lines.append(
                f"lens: put into [projectors.{self.session.projector}]: intrinsics = {{ fx = {i.fx:.2f}, "
                f"fy = {i.fy:.2f}, cx = {i.cx:.2f}, cy = {i.cy:.2f} }}, distortion = "
                f"[{', '.join(f'{d:.6g}' for d in i.distortion)}]"
            )
        self.status.setText("\n".join(lines))

    # -- display ---------------------------------------------------------------------
    def _refresh(self) -> None:
        s = self.session
        for row, r in enumerate(s.rows()):
            status = "check point" if r["check"] else ("misplaced: place again" if r["used"] is False else "placed")
            cells = (
                r["name"],
                "" if r["placed"] is None else f"{r['placed'][0]:.1f}",
                "" if r["placed"] is None else f"{r['placed'][1]:.1f}",
                "" if r["residual_px"] is None else f"{r['residual_px']:.2f}",
                status,
            )
            for col, text in enumerate(cells):
                item = self.table.item(row, col)
                if item is None:
                    item = QTableWidgetItem()
                    self.table.setItem(row, col, item)
                item.setText(text)
                item.setForeground(QColor("#e05050") if r["used"] is False else QColor("#dddddd"))
        self.table.selectRow(s.current)
        u, v = s.crosshair
        self.position.setText(f"{s.current_name}: cross-hair at u {u:.1f}, v {v:.1f}")
        self.summary.setText(s.summary())
        self.warning.setText("\n".join(s.messages()))
        self.apply_button.setEnabled(s.result is not None)
        self.output.update()

    def closeEvent(self, event) -> None:
        if self.scene_view is not None and self.pick_button.isEnabled():
            self.pick_button.setChecked(False)  # the view orbits again on a click
            self.pick_button.setEnabled(False)
            self.scene_view.picked.disconnect(self.add_picked)
        self.output.close()
        super().closeEvent(event)
