"""The uniformity spot on the projector: a full-screen black window with one lit disc.

:class:`QtSpotDisplay` implements
:class:`colorstation.measure.uniformity_session.SpotDisplay`. Like
:class:`gui.outputs.patch_display.QtPatchDisplay` (which it extends), a call from the
session's worker thread blocks until the window is repainted. The spot's
centre is the projector pixel (u, v), mapped to the window as the projector's
image fills it (``resolution`` is the projector's); its radius is
``SPOT_RADIUS`` of the image's width, enough for a spectroradiometer's 1°
field at a few metres.
"""

from __future__ import annotations

from PyQt6.QtCore import QPointF, Qt, QThread, pyqtSignal
from PyQt6.QtGui import QColor, QPainter

from gui.outputs.patch_display import PatchWindow, QtPatchDisplay, drive_8bit

SPOT_RADIUS = 0.02
"""Spot radius as a share of the image's width."""


class SpotWindow(PatchWindow):
    """Black, with a disc of ``colour`` centred at ``centre`` (share of width, height)."""

    def __init__(self):
        super().__init__()
        self.setWindowTitle("colorstation — uniformity spot")
        self.centre = (0.5, 0.5)

    def paintEvent(self, event) -> None:
        p = QPainter(self)
        p.fillRect(self.rect(), QColor(0, 0, 0))
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        p.setPen(Qt.PenStyle.NoPen)
        p.setBrush(self.colour)
        r = SPOT_RADIUS * self.width()
        p.drawEllipse(QPointF(self.centre[0] * self.width(), self.centre[1] * self.height()), r, r)
        p.end()


class QtSpotDisplay(QtPatchDisplay):
    """A spot display on screen ``screen_index`` for a projector of ``resolution`` (w, h)."""

    _spot = pyqtSignal(float, float, int, int, int)

    def __init__(self, resolution, screen_index: int | None = None, parent=None):
        super().__init__(screen_index, parent)
        self.window = SpotWindow()
        self.resolution = resolution
        self.spot: tuple[float, float] | None = None
        self._spot.connect(self._apply_spot, Qt.ConnectionType.BlockingQueuedConnection)

    def show_spot(self, pixel, rgb) -> None:
        """Light pixel (u, v)'s spot with drive ``rgb`` (3,) 0…1; returns once repainted."""
        r, g, b = drive_8bit(rgb)
        u, v = float(pixel[0]), float(pixel[1])
        if QThread.currentThread() is self.thread():
            self._apply_spot(u, v, r, g, b)
        else:
            self._spot.emit(u, v, r, g, b)

    def _apply_spot(self, u: float, v: float, r: int, g: int, b: int) -> None:
        w, h = self.resolution
        self.window.centre = ((u + 0.5) / w, (v + 0.5) / h)
        self.spot = (u, v)
        self._apply(r, g, b)
