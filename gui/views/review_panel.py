"""Review controls: variant, out-of-gamut choice, lightness adjustment (eq. 6), split, display."""

from __future__ import annotations

from PyQt6.QtCore import Qt
from PyQt6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QFormLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

from colorstation.errors import ColorstationError
from gui.model.imaging import DISPLAY_MODES
from gui.model.review import PREVIEW_SCALES
from gui.views import spin_box

OUT_OF_GAMUT = {"black": "Black (paper)", "nearest": "Nearest colour (min ΔE)", "clip": "Clip toward black"}
OUT_OF_GAMUT_TIPS = {
    "black": "Pixels whose colour cannot be reached are driven black (paper Sec. 3.3.2).",
    "nearest": "Out-of-gamut pixels get the reachable colour of smallest ΔE on the object (eq. 14).",
    "clip": "Out-of-gamut pixels get the last reachable colour on the line from the pixel's black.",
}
SPLIT_TIP = (
    "Where two projectors light the same point, solve both images together (paper Sec. 6): "
    "while a projector moves the split follows at a coarser scale, at rest it is solved in full"
)


class ReviewPanel(QWidget):
    """Controls bound to a :class:`StationModel` and a :class:`DisplaySettings`."""

    def __init__(self, model, display, parent=None):
        super().__init__(parent)
        self.model, self.display = model, display
        self.variant = QComboBox()
        self.variant.setToolTip("Paint variant to review ( [ and ] step through them )")
        self.out_of_gamut = QComboBox()
        for key, text in OUT_OF_GAMUT.items():
            self.out_of_gamut.addItem(text, key)
            self.out_of_gamut.setItemData(
                self.out_of_gamut.count() - 1, OUT_OF_GAMUT_TIPS[key], Qt.ItemDataRole.ToolTipRole
            )
        self.S_g = spin_box(0.2, 2.0, 0.05, 2, tip="S_g, eq. 6: scales lightness contrast about the mean L*")
        self.A_g = spin_box(-50.0, 50.0, 1.0, 1, tip="A_g, eq. 6: shifts all lightness (ΔL*)")
        self.A_g_auto = QCheckBox("auto")
        self.A_g_auto.setToolTip(
            "A_g chosen by the solve: the smallest lift with which no pixel needs negative light "
            "(its black, the room and the stray light exceed no colour; Siegl eq. 7–8)"
        )
        reset = QPushButton("Reset")
        reset.setToolTip("S_g = 1, A_g = 0: the variant's own lightness")
        self.split = QCheckBox("Split colour where projectors overlap")
        self.split.setToolTip(SPLIT_TIP)
        self.split_note = QLabel()
        self.split_note.setWordWrap(True)
        self.split_note.hide()
        self.mode = QComboBox()
        for key, text in DISPLAY_MODES.items():
            self.mode.addItem(text, key)
        self.overlay = QCheckBox("Mark out-of-gamut areas (hatch and outline)")
        self.de_max = spin_box(0.5, 50.0, 0.5, 1, tip="ΔE at the top of the heat-map colour scale")
        self.preview_scale = spin_box(
            *PREVIEW_SCALES, 0.05, 2, tip="Resolution of the live overlay relative to the projector"
        )

        review = QGroupBox("Review")
        form = QFormLayout(review)
        form.addRow("Variant", self.variant)
        form.addRow("Out of gamut", self.out_of_gamut)
        light = QHBoxLayout()
        light.addWidget(self.S_g)
        light.addWidget(self.A_g)
        light.addWidget(self.A_g_auto)
        light.addWidget(reset)
        form.addRow("Lightness S_g, A_g", light)
        form.addRow(self.split)
        form.addRow(self.split_note)
        show = QGroupBox("Display")
        form2 = QFormLayout(show)
        form2.addRow("Show", self.mode)
        form2.addRow(self.overlay)
        form2.addRow("Heat map ΔE max", self.de_max)
        form2.addRow("Preview scale", self.preview_scale)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(4, 4, 4, 4)
        layout.addWidget(review)
        layout.addWidget(show)

        self.variant.currentIndexChanged.connect(self._variant_chosen)
        self.out_of_gamut.currentIndexChanged.connect(lambda i: self._apply(out_of_gamut=self.out_of_gamut.itemData(i)))
        self.S_g.valueChanged.connect(lambda v: self._apply(lightness_scale=v))
        self.A_g.valueChanged.connect(lambda v: self._apply(lightness_offset=v))
        self.A_g_auto.toggled.connect(lambda on: self._apply(lightness_offset="auto" if on else self.A_g.value()))
        reset.clicked.connect(lambda: self._apply(lightness_scale=1.0, lightness_offset=0.0))
        self.split.toggled.connect(model.set_split)
        self.mode.currentIndexChanged.connect(lambda i: display.set_mode(self.mode.itemData(i)))
        self.overlay.toggled.connect(display.set_overlay)
        self.de_max.valueChanged.connect(display.set_de_max)
        self.preview_scale.valueChanged.connect(self._scale_chosen)

        model.events.station.connect(self._on_station)
        model.events.variant.connect(self._on_variant)
        model.events.options.connect(self._on_options)
        model.events.frame.connect(self._on_frame)
        model.events.preview_scale.connect(self._on_preview_scale)
        model.events.split.connect(lambda _: self._on_split())
        display.events.mode.connect(self._on_display)
        display.events.overlay.connect(self._on_display)
        display.events.de_max.connect(self._on_display)
        self.setEnabled(False)
        self._on_options(model.options)
        self._on_display()
        self._on_preview_scale(model.preview_scale)
        self._on_split()

    def _apply(self, **changes) -> None:
        try:
            self.model.set_options(**changes)
        except ColorstationError as exc:
            self.model.report_error(str(exc))

    def _variant_chosen(self, index: int) -> None:
        if index >= 0 and self.model.scene is not None:
            self.model.set_variant(self.variant.itemText(index))

    def _scale_chosen(self, value: float) -> None:
        self.model.set_preview_scale(round(value, 2))

    def step_variant(self, step: int) -> None:
        """Select the previous (−1) or next (+1) variant, wrapping around."""
        n = self.variant.count()
        if n:
            self.variant.setCurrentIndex((self.variant.currentIndex() + step) % n)

    def _on_station(self, station) -> None:
        self.variant.blockSignals(True)
        self.variant.clear()
        self.variant.addItems(list(station.scene.variants))
        self.variant.blockSignals(False)
        self._on_variant(self.model.variant)
        self._on_split()
        self.setEnabled(True)

    def _on_variant(self, variant: str) -> None:
        self.variant.blockSignals(True)
        self.variant.setCurrentText(variant)
        self.variant.blockSignals(False)

    def _on_options(self, options) -> None:
        auto = options.lightness_offset == "auto"
        boxes = [(self.S_g, options.lightness_scale)] + ([] if auto else [(self.A_g, options.lightness_offset)])
        for box, value in boxes:
            box.blockSignals(True)
            box.setValue(value)
            box.blockSignals(False)
        self.A_g.setEnabled(not auto)
        self.A_g_auto.blockSignals(True)
        self.A_g_auto.setChecked(auto)
        self.A_g_auto.blockSignals(False)
        self.out_of_gamut.blockSignals(True)
        self.out_of_gamut.setCurrentIndex(self.out_of_gamut.findData(options.out_of_gamut))
        self.out_of_gamut.blockSignals(False)

    def _on_frame(self, projector: str, kind: str) -> None:
        """With A_g "auto", the spin box shows the offset the frame on screen was solved with."""
        state = self.model.projectors.get(projector)
        shown = state.display_frame() if state is not None else None
        if self.A_g_auto.isChecked() and shown is not None:
            self.A_g.blockSignals(True)
            self.A_g.setValue(float(shown.frame.lightness_offset))
            self.A_g.blockSignals(False)

    def _on_preview_scale(self, scale: float) -> None:
        self.preview_scale.blockSignals(True)
        self.preview_scale.setValue(scale)
        self.preview_scale.blockSignals(False)

    def _on_split(self) -> None:
        """The checkbox follows the model; it needs two projectors; the note says who is left out."""
        self.split.blockSignals(True)
        self.split.setChecked(self.model.split)
        self.split.blockSignals(False)
        two = self.model.scene is None or len(self.model.projectors) >= 2
        self.split.setEnabled(two)
        self.split.setToolTip(SPLIT_TIP if two else "The scene has one projector: nothing to split")
        note = self.model.split_note()
        self.split_note.setText(note or "")
        self.split_note.setVisible(note is not None)

    def _on_display(self, *_) -> None:
        d = self.display
        for widget, setter, value in (
            (self.mode, self.mode.setCurrentIndex, self.mode.findData(d.mode)),
            (self.overlay, self.overlay.setChecked, d.overlay),
            (self.de_max, self.de_max.setValue, d.de_max),
        ):
            widget.blockSignals(True)
            setter(value)
            widget.blockSignals(False)
