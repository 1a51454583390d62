"""Aiming on the projector during a ΔE validation: the marker window and the Qt aimer.

:class:`QtAimer` implements :class:`colorstation.validation.measure.Aimer`
for the validation dialog. Before each reading, called from the worker
thread, it shows the compensated image full screen on the projector's screen
with an aiming marker at the point's pixel (:func:`draw_marker`), tells the
dialog where the point is, and waits for the engineer's Measure (with the
simulated instrument only when asked to pause). Then it shows the plain
compensated image and returns, so the instrument reads the object lit by the
image alone. Both window changes go through a blocking queued connection and
return only once the window is repainted, as :class:`gui.outputs.patch_display.QtPatchDisplay`
does for the measurement patch.
"""

from __future__ import annotations

import threading

import numpy as np
from PyQt6.QtCore import QObject, QPointF, QRectF, Qt, QThread, pyqtSignal
from PyQt6.QtGui import QColor, QFont, QGuiApplication, QImage, QPainter, QPen

from gui.outputs.windows import ProjectorOutputWindow

MARKER_GAP = 6  # px left clear around the pixel: the spot itself shows the image, not the cross
MARKER_ARM = 48  # px from the pixel to the end of each crosshair arm
MARKER_RADIUS = 22


class ValidationStopped(Exception):
    """Stop was pressed: the validation ends before the next reading (the journal keeps the rest)."""


def draw_marker(image: QImage, pixel: tuple[int, int], number: int) -> QImage:
    """A copy of ``image`` with the aiming marker at ``pixel`` (u, v), labelled ``number``.

    A crosshair with a ``MARKER_GAP`` gap at the centre and a circle, drawn
    white on a black outline so it stands out on any drive colour.
    """
    marked = image.copy()
    u, v = pixel[0] + 0.5, pixel[1] + 0.5  # the centre of the pixel
    arms = [
        ((u - MARKER_ARM, v), (u - MARKER_GAP, v)),
        ((u + MARKER_GAP, v), (u + MARKER_ARM, v)),
        ((u, v - MARKER_ARM), (u, v - MARKER_GAP)),
        ((u, v + MARKER_GAP), (u, v + MARKER_ARM)),
    ]
    p = QPainter(marked)
    p.setRenderHint(QPainter.RenderHint.Antialiasing)
    font = QFont()
    font.setPixelSize(22)
    font.setBold(True)
    p.setFont(font)
    label = QRectF(u + MARKER_RADIUS + 4, v - MARKER_RADIUS - 30, 80, 28)
    for colour, width in ((QColor("black"), 5.0), (QColor("white"), 2.0)):
        p.setPen(QPen(colour, width))
        for a, b in arms:
            p.drawLine(QPointF(*a), QPointF(*b))
        p.drawEllipse(QPointF(u, v), MARKER_RADIUS, MARKER_RADIUS)
    p.fillRect(label.adjusted(-2, 0, 0, 0).intersected(QRectF(marked.rect())), QColor("black"))
    p.setPen(QColor("white"))
    p.drawText(label, Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignVCenter, str(number))
    p.end()
    return marked


class AimingWindow(ProjectorOutputWindow):
    """The projector's output window with an optional aiming marker over the image."""

    def __init__(self, name: str, width: int, height: int):
        super().__init__(name, width, height)
        self.marker: tuple[tuple[int, int], int] | None = None  # (pixel, point number)
        self._marked: QImage | None = None

    def set_marker(self, pixel: tuple[int, int] | None, number: int = 0) -> None:
        """Mark ``pixel`` (u, v) with ``number``; ``None`` shows the plain image."""
        self.marker = None if pixel is None else (tuple(pixel), number)
        self._marked = None if pixel is None or self.image is None else draw_marker(self.image, pixel, number)
        self.update()

    def shown_image(self) -> QImage | None:
        return self._marked if self._marked is not None else super().shown_image()


class QtAimer(QObject):
    """The validation's aimer, on screen ``screen_index`` (``None``: the last screen).

    Create it on the UI thread; :meth:`aim` is called from the worker.

    Parameters
    ----------
    screen_index : int or None, where the projector's screen is
    parent : QObject, optional

    Signals: ``aiming(point, done, total)`` when a point is marked,
    ``waiting(bool)`` while it waits for :meth:`measure`.
    """

    aiming = pyqtSignal(object, int, int)  # ValidationPoint, done, total
    waiting = pyqtSignal(bool)
    _requested = pyqtSignal(object, object, int)  # drive image or None, pixel or None, point number

    def __init__(self, screen_index: int | None = None, parent: QObject | None = None):
        super().__init__(parent)
        self.screen_index = screen_index
        self.window: AimingWindow | None = None
        self.name, self.inner = "", None
        self.pause = True
        self._go = threading.Event()
        self._stop = threading.Event()
        self._requested.connect(self._apply, Qt.ConnectionType.BlockingQueuedConnection)

    def prepare(self, name: str, drive_rgb: np.ndarray, inner=None, pause: bool = True) -> None:
        """Before a run (worker thread): the image to show and how to aim.

        Parameters
        ----------
        name : projector name (window title)
        drive_rgb : (h, w, 3) uint8 drive image, :func:`gui.model.imaging.drive_image` of the solved frame
        inner : the simulated instrument's aimer (``SimulatedProjection``), called last; ``None``: a real one
        pause : wait for :meth:`measure` at each point (always on with a real instrument)
        """
        self.name, self.inner, self.pause = name, inner, pause or inner is None
        self._call(drive_rgb, None, 0)

    def aim(self, point, done: int, total: int) -> None:
        """Mark ``point``, wait for Measure (if pausing), show the plain image, then return."""
        if self._stop.is_set():
            raise ValidationStopped(f"stopped after {done} of {total} points")
        self._call(None, point.pixel, point.index)
        self.aiming.emit(point, done, total)
        if self.pause:
            self._go.clear()
            self.waiting.emit(True)
            self._go.wait()
            self.waiting.emit(False)
            if self._stop.is_set():
                self._call(None, None, 0)
                raise ValidationStopped(f"stopped after {done} of {total} points")
        self._call(None, None, 0)  # repainted without the marker before the instrument reads
        if self.inner is not None:
            self.inner.aim(point, done, total)

    def measure(self) -> None:
        """The engineer has aimed: take the reading (any thread)."""
        self._go.set()

    def rearm(self) -> None:
        """Before a new run: forget an earlier Stop."""
        self._stop.clear()

    def request_stop(self) -> None:
        """Stop before the next reading; a wait for Measure ends at once (any thread)."""
        self._stop.set()
        self._go.set()

    def screen(self):
        """The QScreen of the projector (an index past the last screen means the last one)."""
        screens = QGuiApplication.screens()
        index = len(screens) - 1 if self.screen_index is None else self.screen_index
        return screens[max(0, min(index, len(screens) - 1))]

    def close(self) -> None:
        """Hide the window (UI thread)."""
        if self.window is not None:
            self.window.hide()

    def _call(self, rgb, pixel, number: int) -> None:
        if QThread.currentThread() is self.thread():
            self._apply(rgb, pixel, number)
        else:
            self._requested.emit(rgb, pixel, number)

    def _apply(self, rgb, pixel, number: int) -> None:
        if rgb is not None:
            h, w, _ = rgb.shape
            if self.window is None or self.window.projector_size != (w, h) or self.window.name != self.name:
                if self.window is not None:
                    self.window.close()
                self.window = AimingWindow(self.name, w, h)
            self.window.set_image(rgb)
        if not self.window.isVisible():
            self.window.show_on(self.screen())
        self.window.set_marker(pixel, number)
        self.window.repaint()  # synchronous: painted before the worker goes on
