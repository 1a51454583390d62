"""Full-screen projector output windows: one per projector, on the screen chosen for it.

The compensated image is drawn at exactly one image pixel per device pixel at
the top-left of the screen: no scaling, no smoothing, no colour space attached
to the image (so Qt converts nothing; the OS colour management must be off for
the projector's output, see docs/gui.md). A test-pattern mode shows a 1-pixel
border, a 100-pixel grid, the centre and the LUT measurement pixel, and grey
and primary ramps, to check alignment and that no scaling happens.
"""

from __future__ import annotations

from PyQt6.QtCore import QPointF, QRectF, Qt
from PyQt6.QtGui import QColor, QGuiApplication, QImage, QLinearGradient, QPainter, QPen
from PyQt6.QtWidgets import QCheckBox, QComboBox, QGridLayout, QLabel, QPushButton, QWidget

from gui.model.imaging import drive_image
from gui.outputs.fullscreen import FullScreenWindow
from gui.views import qimage


def test_pattern(width: int, height: int, measurement_pixel=None) -> QImage:
    """The alignment pattern at the projector's resolution."""
    image = QImage(width, height, QImage.Format.Format_RGB888)
    image.fill(QColor("black"))
    p = QPainter(image)
    p.setPen(QPen(QColor(90, 90, 90), 0))
    for x in range(0, width, 100):
        p.drawLine(x, 0, x, height - 1)
    for y in range(0, height, 100):
        p.drawLine(0, y, width - 1, y)
    p.setPen(QPen(QColor("white"), 0))
    p.drawRect(0, 0, width - 1, height - 1)  # the outermost pixels: all four must be visible
    cx, cy = (width - 1) / 2, (height - 1) / 2
    p.drawLine(QPointF(cx - 40, cy), QPointF(cx + 40, cy))
    p.drawLine(QPointF(cx, cy - 40), QPointF(cx, cy + 40))
    if measurement_pixel is not None:
        u, v = measurement_pixel
        p.setPen(QPen(QColor(255, 200, 0), 0))
        p.drawEllipse(QPointF(u, v), 12, 12)
        p.drawText(QPointF(u + 16, v - 8), f"LUT measurement pixel {u:g}, {v:g}")
    bar_h = max(8, height // 24)
    for i, colour in enumerate(("white", "red", "lime", "blue")):  # ramps from 0 to full drive
        gradient = QLinearGradient(width * 0.1, 0, width * 0.9, 0)
        gradient.setColorAt(0, QColor("black"))
        gradient.setColorAt(1, QColor(colour))
        p.fillRect(QRectF(width * 0.1, height * 0.7 + i * bar_h, width * 0.8, bar_h), gradient)
    p.setPen(QColor("white"))
    p.drawText(
        QRectF(0, height * 0.2, width, 40),
        Qt.AlignmentFlag.AlignCenter,
        f"{width} × {height} px — every grid line 1 px, border on the outermost pixels",
    )
    p.end()
    return image


class ProjectorOutputWindow(FullScreenWindow):
    """A frameless window that shows one projector's image 1:1 (Esc hides it)."""

    def __init__(self, name: str, width: int, height: int, measurement_pixel=None):
        super().__init__(f"colorstation — projector {name}")
        self.name, self.projector_size = name, (width, height)
        self.image: QImage | None = None
        self.pattern = test_pattern(width, height, measurement_pixel)
        self.show_pattern = False
        self.resize(width, height)

    def set_image(self, rgb) -> None:
        """The drive image (h, w, 3) uint8 at the projector's resolution."""
        self.image = qimage(rgb)
        self.update()

    def set_test_pattern(self, on: bool) -> None:
        self.show_pattern = on
        self.update()

    def shown_image(self) -> QImage | None:
        return self.pattern if self.show_pattern else self.image

    def size_note(self) -> str:
        """How the screen's device pixels compare with the projector's resolution."""
        screen = self.screen()
        if screen is None:
            return ""
        dpr = screen.devicePixelRatio()
        w, h = round(screen.size().width() * dpr), round(screen.size().height() * dpr)
        W, H = self.projector_size
        if (w, h) == (W, H):
            return f"{w} × {h}: exact"
        return f"screen {w} × {h} ≠ projector {W} × {H}: drawn 1:1 at the top-left"

    def paintEvent(self, event) -> None:
        p = QPainter(self)
        p.fillRect(self.rect(), QColor("black"))
        image = self.shown_image()
        if image is not None:
            image.setDevicePixelRatio(self.devicePixelRatioF())  # one image pixel per device pixel
            p.drawImage(0, 0, image)
        p.end()


class OutputsPanel(QWidget):
    """Per projector: the screen it goes to, show full screen, test pattern."""

    def __init__(self, model, parent=None):
        super().__init__(parent)
        self.model = model
        self.windows: dict[str, ProjectorOutputWindow] = {}
        self.rows: dict[str, tuple[QComboBox, QPushButton, QCheckBox, QLabel]] = {}
        self.grid = QGridLayout(self)
        self.grid.setContentsMargins(4, 4, 4, 4)
        model.events.station.connect(self._on_station)
        model.events.frame.connect(self._on_frame)
        app = QGuiApplication.instance()
        app.screenAdded.connect(lambda _: self._fill_screens())
        app.screenRemoved.connect(lambda _: self._fill_screens())

    def _on_station(self, station) -> None:
        self.close_windows()
        while self.grid.count():
            self.grid.takeAt(0).widget().deleteLater()
        self.rows.clear()
        for r, (name, spec) in enumerate(station.scene.projectors.items()):
            intr = spec.intrinsics
            self.windows[name] = ProjectorOutputWindow(name, intr.width, intr.height, spec.lut.measurement_pixel)
            screen, show, pattern, note = QComboBox(), QPushButton("Show"), QCheckBox("Test pattern"), QLabel()
            show.setCheckable(True)
            show.setToolTip("Full screen on the chosen screen (F11 toggles all, Esc in the window hides it)")
            self.grid.addWidget(QLabel(f"{name} ({intr.width} × {intr.height})"), r, 0)
            self.grid.addWidget(screen, r, 1)
            self.grid.addWidget(show, r, 2)
            self.grid.addWidget(pattern, r, 3)
            self.grid.addWidget(note, r, 4)
            show.toggled.connect(lambda on, n=name: self.show_output(n, on))
            pattern.toggled.connect(lambda on, n=name: self.windows[n].set_test_pattern(on))
            screen.currentIndexChanged.connect(lambda _, n=name: self._screen_changed(n))
            self.rows[name] = (screen, show, pattern, note)
        self._fill_screens()

    def _fill_screens(self) -> None:
        screens = QGuiApplication.screens()
        for i, (screen_box, *_rest) in enumerate(self.rows.values()):
            screen_box.blockSignals(True)
            current = screen_box.currentText()
            screen_box.clear()
            for s in screens:
                g = s.geometry()
                screen_box.addItem(f"{s.name()} ({g.width()} × {g.height()})")
            # default: projector k on screen k + 1, the main window keeps screen 0
            default = min(i + 1, len(screens) - 1)
            index = screen_box.findText(current)
            screen_box.setCurrentIndex(index if index >= 0 else default)
            screen_box.blockSignals(False)

    def _screen_changed(self, name: str) -> None:
        if self.windows[name].isVisible():
            self.show_output(name, True)

    def show_output(self, name: str, on: bool) -> None:
        window = self.windows[name]
        screen_box, show, _, note = self.rows[name]
        if on:
            screens = QGuiApplication.screens()
            self._update_image(name)
            window.show_on(screens[max(0, min(screen_box.currentIndex(), len(screens) - 1))])
            note.setText(window.size_note())
        else:
            window.hide()
            note.clear()
        show.blockSignals(True)
        show.setChecked(on)
        show.blockSignals(False)

    def toggle_all(self) -> None:
        """Show every output if any is hidden, else hide them all (F11)."""
        on = not all(w.isVisible() for w in self.windows.values())
        for name in self.windows:
            self.show_output(name, on)

    def set_test_pattern_all(self, on: bool) -> None:
        for _, _, pattern, _ in self.rows.values():
            pattern.setChecked(on)

    def _on_frame(self, name: str, kind: str) -> None:
        if kind == "full" and name in self.windows and self.windows[name].isVisible():
            self._update_image(name)

    def _update_image(self, name: str) -> None:
        """The newest full-resolution frame into the output window (black until there is one)."""
        solved = self.model.projectors[name].frames.get("full")
        if solved is not None:
            self.windows[name].set_image(drive_image(solved.frame))

    def close_windows(self) -> None:
        for window in self.windows.values():
            window.close()
            window.deleteLater()
        self.windows.clear()
