"""The frameless full-screen window a projector shows: the output image and the measurement patch.

No cursor, opaque painting, Esc hides it; :meth:`FullScreenWindow.show_on`
puts it full screen on a chosen screen (the projector's).
"""

from __future__ import annotations

from PyQt6.QtCore import Qt
from PyQt6.QtWidgets import QWidget


class FullScreenWindow(QWidget):
    """A frameless top-level window titled ``title``, for a projector's screen (Esc hides it)."""

    def __init__(self, title: str):
        super().__init__(None, Qt.WindowType.FramelessWindowHint | Qt.WindowType.Window)
        self.setWindowTitle(title)
        self.setCursor(Qt.CursorShape.BlankCursor)
        self.setAttribute(Qt.WidgetAttribute.WA_OpaquePaintEvent)

    def show_on(self, screen) -> None:
        """Full screen on ``screen`` (a QScreen)."""
        self.setScreen(screen)
        self.setGeometry(screen.geometry())
        self.showFullScreen()

    def keyPressEvent(self, event) -> None:
        if event.key() == Qt.Key.Key_Escape:
            self.hide()
        else:
            super().keyPressEvent(event)
