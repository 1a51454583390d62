"""The measurement patch on the projector: a frameless full-screen window of one colour.

:class:`QtPatchDisplay` implements :class:`colorstation.measure.session.PatchDisplay`.
The session calls :meth:`QtPatchDisplay.show` from its worker thread; the call is
marshalled to the UI thread through a blocking queued connection and returns
only once the window has been repainted with the new colour, so the
instrument measures the new patch (the projector's own frame delay is what the
session's ``settle_s`` covers). Drive values 0…1 become 8-bit values
``round(rgb · 255)``; the colour is filled as is, with no scaling and no colour
space attached (the OS colour management must be off for the projector's
output, see docs/gui.md).
"""

from __future__ import annotations

import numpy as np
from PyQt6.QtCore import QObject, Qt, QThread, pyqtSignal
from PyQt6.QtGui import QColor, QGuiApplication, QPainter

from gui.outputs.fullscreen import FullScreenWindow


def drive_8bit(rgb) -> tuple[int, int, int]:
    """Drive values (3,) 0…1 → 8-bit ``round(rgb · 255)`` (values outside 0…1 are clipped)."""
    values = np.clip(np.asarray(rgb, dtype=np.float64).reshape(3), 0.0, 1.0)
    r, g, b = (int(v) for v in np.round(values * 255.0))
    return r, g, b


class PatchWindow(FullScreenWindow):
    """The full-screen window: nothing but one uniform colour (Esc hides it)."""

    def __init__(self):
        super().__init__("colorstation — measurement patch")
        self.colour = QColor(0, 0, 0)

    def paintEvent(self, event) -> None:
        p = QPainter(self)
        p.fillRect(self.rect(), self.colour)
        p.end()


class QtPatchDisplay(QObject):
    """A patch display on screen ``screen_index`` (``None``: the last screen, where a
    projector usually is). Create it on the UI thread; :meth:`show` may be called
    from any thread."""

    _requested = pyqtSignal(int, int, int)

    def __init__(self, screen_index: int | None = None, parent: QObject | None = None):
        super().__init__(parent)
        self.screen_index = screen_index
        self.window = PatchWindow()
        self.shown: tuple[int, int, int] | None = None
        self._requested.connect(self._apply, Qt.ConnectionType.BlockingQueuedConnection)

    def screen(self):
        """The QScreen the patch goes to (an index past the last screen means the last one)."""
        screens = QGuiApplication.screens()
        index = len(screens) - 1 if self.screen_index is None else self.screen_index
        return screens[max(0, min(index, len(screens) - 1))]

    def open(self) -> None:
        """Show the window full screen on the chosen screen (UI thread)."""
        self.window.show_on(self.screen())

    def close(self) -> None:
        """Hide the window (UI thread)."""
        self.window.hide()

    def show(self, rgb) -> None:
        """Display drive values ``rgb`` (3,) 0…1 and return once the window is repainted."""
        r, g, b = drive_8bit(rgb)
        if QThread.currentThread() is self.thread():
            self._apply(r, g, b)
        else:
            self._requested.emit(r, g, b)

    def _apply(self, r: int, g: int, b: int) -> None:
        if not self.window.isVisible():
            self.open()
        self.window.colour = QColor(r, g, b)
        self.window.repaint()  # synchronous: painted before show() returns
        self.shown = (r, g, b)
