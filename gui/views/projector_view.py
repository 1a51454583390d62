"""The 2D view of one projector's image: zoom, pan, pixel read-out, gamut overlay.

Scene coordinates are projector pixels (pixel u covers [u, u + 1)), whatever
the resolution of the frame shown, so zoom, pan and the read-out stay put
when the full-resolution frame replaces the preview.
"""

from __future__ import annotations

import numpy as np
from PyQt6.QtCore import QRectF, Qt, pyqtSignal
from PyQt6.QtGui import QBrush, QColor, QFont, QPainter, QPen, QPixmap, QTransform
from PyQt6.QtWidgets import (
    QGraphicsPixmapItem,
    QGraphicsScene,
    QGraphicsView,
    QHBoxLayout,
    QLabel,
    QSizePolicy,
    QVBoxLayout,
    QWidget,
)

from colorstation.solve.frame import MASK_FALLBACK, MASK_IN_GAMUT, MASK_OFF, MASK_OVERLAP
from gui.model.imaging import (
    FALLBACK_COLOUR,
    HEAT_LUT,
    HEAT_MODES,
    INDIRECT_SHARE_MAX,
    OVERLAP_COLOUR,
    compose,
    pixel_readout,
)
from gui.views import qimage

MASK_NAMES = {
    MASK_OFF: "off object",
    MASK_IN_GAMUT: "in gamut",
    MASK_FALLBACK: "OUT OF GAMUT",
    MASK_OVERLAP: "overlap, split",
}
ZOOM_RANGE = (0.05, 40.0)  # screen pixels per projector pixel
LEGEND_OVERLAP = "overlap, split (class 3)"  # reproduced by the two projectors together


class ProjectorView(QGraphicsView):
    """Zoomable, pannable image in projector pixel coordinates.

    ``hovered(u, v)``: the projector pixel under the mouse, (-1, -1) when outside.
    Wheel zooms about the cursor, drag pans, F fits, 1 shows 1:1.
    """

    hovered = pyqtSignal(int, int)

    def __init__(self, width: int, height: int, parent=None):
        super().__init__(parent)
        self.projector_size = (width, height)
        self.setScene(QGraphicsScene(0, 0, width, height, self))
        self.item = QGraphicsPixmapItem()
        self.item.setTransformationMode(Qt.TransformationMode.FastTransformation)  # sharp pixels
        self.scene().addItem(self.item)
        self.setBackgroundBrush(QColor(30, 31, 34))
        self.setDragMode(QGraphicsView.DragMode.ScrollHandDrag)
        self.setTransformationAnchor(QGraphicsView.ViewportAnchor.AnchorUnderMouse)
        self.setMouseTracking(True)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Expanding)
        self.banner: str | None = None
        self._fitted = True

    def set_image(self, rgb: np.ndarray) -> None:
        """Show an (h, w, 3) uint8 image stretched over the projector's pixels."""
        h, w, _ = rgb.shape
        self.item.setPixmap(QPixmap.fromImage(qimage(rgb)))
        W, H = self.projector_size
        self.item.setTransform(QTransform.fromScale(W / w, H / h))

    def zoom(self) -> float:
        return self.transform().m11()

    def set_zoom(self, factor: float) -> None:
        factor = float(np.clip(factor, *ZOOM_RANGE))
        self._fitted = False
        self.setTransform(QTransform.fromScale(factor, factor))

    def fit(self) -> None:
        self._fitted = True
        self.fitInView(self.sceneRect(), Qt.AspectRatioMode.KeepAspectRatio)

    def resizeEvent(self, event) -> None:
        super().resizeEvent(event)
        if self._fitted:
            self.fit()

    def wheelEvent(self, event) -> None:
        step = 1.25 ** (event.angleDelta().y() / 120)
        self.set_zoom(self.zoom() * step)

    def keyPressEvent(self, event) -> None:
        if event.key() == Qt.Key.Key_F:
            self.fit()
        elif event.key() == Qt.Key.Key_1:
            self.set_zoom(1.0)
        else:
            super().keyPressEvent(event)

    def mouseMoveEvent(self, event) -> None:
        super().mouseMoveEvent(event)
        p = self.mapToScene(event.position().toPoint())
        W, H = self.projector_size
        u, v = int(np.floor(p.x())), int(np.floor(p.y()))
        self.hovered.emit(*((u, v) if 0 <= u < W and 0 <= v < H else (-1, -1)))

    def leaveEvent(self, event) -> None:
        super().leaveEvent(event)
        self.hovered.emit(-1, -1)

    def set_banner(self, text: str | None) -> None:
        self.banner = text
        self.viewport().update()

    def drawForeground(self, painter: QPainter, rect: QRectF) -> None:
        if not self.banner:
            return
        painter.save()
        painter.resetTransform()
        font = QFont(self.font())
        font.setBold(True)
        font.setPointSizeF(font.pointSizeF() * 1.3)
        painter.setFont(font)
        box = QRectF(0, 0, self.viewport().width(), 36)
        painter.fillRect(box, QColor(200, 30, 30, 220))
        painter.setPen(QColor("white"))
        painter.drawText(box, Qt.AlignmentFlag.AlignCenter, self.banner)
        painter.restore()


class Legend(QWidget):
    """Swatches for the overlay, and the ΔE colour bar in heat-map mode."""

    def __init__(self, display, parent=None):
        super().__init__(parent)
        self.display = display
        self.setMinimumHeight(22)
        for event in self._events():
            event.connect(self._on_display)

    def _events(self):
        return (self.display.events.mode, self.display.events.overlay, self.display.events.de_max)

    def _on_display(self, *_) -> None:
        self.update()

    def detach(self) -> None:
        """Stop listening (before the widget goes)."""
        for event in self._events():
            event.disconnect(self._on_display)

    def paintEvent(self, event) -> None:
        p = QPainter(self)
        p.setPen(self.palette().windowText().color())
        x, h = 4, self.height()
        magenta = QColor(*FALLBACK_COLOUR)
        if self.display.mode in HEAT_MODES:
            heat = self.display.mode == "heatmap"
            low, high = (
                ("ΔE 0", f"≥ {self.display.de_max:g}") if heat else ("indirect 0 %", f"≥ {INDIRECT_SHARE_MAX:.0%}")
            )
            p.drawText(QRectF(x, 0, 80, h), Qt.AlignmentFlag.AlignVCenter, low)
            x += 40 if heat else 80
            for i in range(160):
                p.fillRect(QRectF(x + i, 5, 1, h - 10), QColor(*HEAT_LUT[int(i * 255 / 159)]))
            x += 166
            p.drawText(QRectF(x, 0, 60, h), Qt.AlignmentFlag.AlignVCenter, high)
            x += 64
        if self.display.overlay:
            if self.display.mode not in HEAT_MODES:
                p.fillRect(QRectF(x, 4, 28, h - 8), QBrush(magenta, Qt.BrushStyle.BDiagPattern))
            p.setPen(QPen(magenta, 2))
            p.drawRect(QRectF(x, 4, 28, h - 8))
            p.setPen(self.palette().windowText().color())
            p.drawText(QRectF(x + 34, 0, 220, h), Qt.AlignmentFlag.AlignVCenter, "out of gamut (fallback)")
            x += 220
            p.setPen(QPen(QColor(*OVERLAP_COLOUR), 2))
            p.drawRect(QRectF(x, 4, 28, h - 8))
            p.setPen(self.palette().windowText().color())
            p.drawText(QRectF(x + 34, 0, 200, h), Qt.AlignmentFlag.AlignVCenter, LEGEND_OVERLAP)
        p.end()


def shown_label(state, solved) -> str:
    """The line over the view: kind, size, split (moving: reduced scale, lag) or alone (split pending…), solve time."""
    h, w = solved.frame.mask.shape
    if solved.job.pair is not None:
        note = state.moving_note(solved)
        how = " · split" + ("" if note is None else f" · {note}")
    elif state.split_pending():
        how = " · split pending…"
    else:
        how = ""
    return f"{solved.job.kind} {w} × {h}{how} · solved in {solved.solve_ms:.0f} ms"


def readout_text(values: dict | None, u: int, v: int) -> str:
    """One line for the read-out strip."""
    if values is None:
        return "Move the mouse over the image to read a pixel."
    head = f"pixel {u}, {v} · {MASK_NAMES.get(values['mask'], '?')}"
    if values["mask"] == MASK_OFF:
        return head

    def lab(x):
        return "—" if not np.all(np.isfinite(x)) else f"{x[0]:5.1f} {x[1]:6.1f} {x[2]:6.1f}"

    rgb = values["rgb"]
    drive = "—" if not np.all(np.isfinite(rgb)) else " ".join(f"{c:.3f}" for c in rgb)
    de = values["delta_E"]
    indirect = values.get("indirect_Y")
    return (
        f"{head} · desired L*a*b* {lab(values['desired_Lab'])} · achieved {lab(values['achieved_Lab'])}"
        f" · drive RGB {drive} · ΔE {'—' if not np.isfinite(de) else f'{de:.2f}'}"
        + ("" if indirect is None or not np.isfinite(indirect) else f" · indirect Y {indirect:.2f} cd/m²")
    )


class ProjectorPanel(QWidget):
    """One projector: title line, the view, the legend and the pixel read-out."""

    def __init__(self, model, display, name: str, parent=None):
        super().__init__(parent)
        self.model, self.display, self.name = model, display, name
        intr = model.scene.projectors[name].intrinsics
        self.view = ProjectorView(intr.width, intr.height)
        self.title = QLabel()
        self.title.setStyleSheet("font-weight: bold;")
        self.shown = QLabel()
        self.shown.setAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
        self.readout = QLabel(readout_text(None, -1, -1))
        self.readout.setFont(QFont("DejaVu Sans Mono", 9))
        self.readout.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        # the text lines are clipped, never widen the window: their width changes with the fonts a machine
        # has and with every solve time shown
        for label in (self.title, self.shown, self.readout):
            label.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        top = QHBoxLayout()
        top.addWidget(self.title, 1)
        top.addWidget(self.shown, 1)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        layout.addLayout(top)
        layout.addWidget(self.view, 1)
        self.legend = Legend(display)
        layout.addWidget(self.legend)
        layout.addWidget(self.readout)
        self.title.setText(f"{name} — {intr.width} × {intr.height} px")
        self._hover = (-1, -1)
        self._showing = None  # the SolvedFrame on screen
        self.view.hovered.connect(self._on_hovered)
        self._connections = [
            (model.events.frame, self._on_frame),
            (model.events.tracking, self._on_tracking),
            (model.events.split, self._on_display),
        ]
        self._connections += [(event, self._on_display) for event in self.legend._events()]
        for event, handler in self._connections:
            event.connect(handler)

    def detach(self) -> None:
        """Stop listening to the model and the display settings (before the panel goes)."""
        for event, handler in self._connections:
            event.disconnect(handler)
        self.legend.detach()

    def _on_display(self, *_) -> None:
        self.refresh(force=True)

    def _on_frame(self, name: str, _kind: str) -> None:
        # a partner's new frame can make this projector's split frame current or stale
        if name == self.name or self.model.projectors[self.name].partner is not None:
            self.refresh()

    def _on_tracking(self, name: str) -> None:
        if name == self.name:
            lost = self.model.projectors[name].tracking_lost
            self.view.set_banner("TRACKING LOST — image frozen at the last pose" if lost else None)

    def refresh(self, force: bool = False) -> None:
        solved = self.model.projectors[self.name].display_frame()
        if solved is None or (solved is self._showing and not force):
            return
        self._showing = solved
        scale = solved.job.scale
        d = self.display
        image = compose(solved.frame, d.mode, self.model.scene.white.XYZ_n, scale, d.overlay, d.de_max)
        self.view.set_image(image)
        self.shown.setText(shown_label(self.model.projectors[self.name], solved))
        self._on_hovered(*self._hover)

    def _on_hovered(self, u: int, v: int) -> None:
        self._hover = (u, v)
        self.readout.setText(readout_text(self.pixel_values(u, v) if u >= 0 else None, u, v))

    def pixel_values(self, u: int, v: int) -> dict | None:
        """Read-out values at projector pixel (u, v) of the frame on screen."""
        solved = self._showing
        if solved is None:
            return None
        s = solved.job.scale
        return pixel_readout(solved.frame, int(np.floor((u + 0.5) * s)), int(np.floor((v + 0.5) * s)))
