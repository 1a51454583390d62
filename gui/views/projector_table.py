"""Per-projector figures: pose source, status, in-gamut share, fallback ΔE, rates, latency,
the image shown (split or alone), the overlap figures of a split frame and the LUT inverted
(measured grid, or the model fitted to a sparse one with its leave-out ΔE; full report in the tooltip)."""

from __future__ import annotations

from PyQt6.QtCore import Qt, QTimer
from PyQt6.QtGui import QColor
from PyQt6.QtWidgets import QAbstractItemView, QHeaderView, QTableWidget, QTableWidgetItem

COLUMNS = (
    "Projector",
    "Pose",
    "Status",
    "In gamut",
    "Fallback ΔE mean / p95 / max",
    "Overlay fps",
    "Image fps",
    "Latency ms",
    "Image shown",
    "Overlap reproduced",
    "LUT",
)
REFRESH_MS = 250


def projector_row(model, name: str) -> list[str]:
    """The table's texts for projector ``name`` (also used by the status bar and tests)."""
    state = model.projectors[name]
    solved = state.display_frame()
    status = {"tracking lost": "TRACKING LOST", "solving": "solving…"}.get(state.status(), state.status())
    share, fallback = "—", "—"
    if solved is not None:
        s = solved.stats
        if s["in_gamut_fraction"] is not None:
            share = f"{100 * s['in_gamut_fraction']:.1f} %"
        de = s["fallback_delta_E"]
        fallback = "none" if de["mean"] is None else f"{de['mean']:.1f} / {de['p95']:.1f} / {de['max']:.1f}"
    overlay = model.overlay_kind(name)  # the preview, or the split while it follows the motion
    latency = state.latency_ms.get(overlay)  # pose due → overlay accepted; meaningful while moving
    live = latency is not None and state.source in ("trajectory", "tracking") and not state.tracking_lost
    return [
        name,
        state.source,
        status,
        share,
        fallback,
        f"{model.rate(name, overlay):.1f}",
        f"{model.rate(name, 'full'):.1f}",
        f"{latency:.0f}" if live else "—",
        shown_text(state),
        overlap_text(solved),
        lut_text(model, name)[0],
    ]


def lut_text(model, name: str) -> tuple[str, str]:
    """The LUT inverted and its model fit: short text for the table, the full report for the tooltip.

    Read once a frame is solved (the projector's LUTs exist then; nothing is built here).
    """
    state = model.projectors[name]
    if state.display_frame() is None or model.station is None:
        return "—", ""
    fit = model.station.luts(name).lut_fit
    grid = "×".join(map(str, fit.grid))
    if not fit.fitted:
        return f"{grid} measured", fit.summary()
    if fit.leave_out_mean is None:
        return f"{grid} model", fit.summary()
    return f"{grid} model · leave-out ΔE {fit.leave_out_mean:.2f} / {fit.leave_out_max:.2f}", fit.summary()


def shown_text(state) -> str:
    """Which image is on screen: split with the partner (while the pair moves: at which reduced
    scale, how far behind the poses), or the projector alone."""
    solved = state.display_frame()
    if solved is None:
        return "—"
    if solved.job.pair is not None:
        partner = solved.job.pair[1] if solved.job.pair[0] == state.name else solved.job.pair[0]
        note = state.moving_note(solved)
        return f"split with {partner} ({solved.job.kind}{'' if note is None else ' · ' + note})"
    return "alone · split pending…" if state.split_pending() else "alone"


def overlap_text(solved) -> str:
    """``frame.stats()["overlap"]`` of a split frame: reproduced (mask class 3) of the overlap
    pixels, and what the search and the greedy split each reproduce; "—" for a frame alone."""
    overlap = solved.stats.get("overlap") if solved is not None else None
    if not overlap:
        return "—"
    if not overlap["pixels"]:
        return f"{overlap['role']}: no overlap"
    share = 100 * overlap["solved_fraction"]
    counts = "".join(
        f" · {method} {overlap[f'{method}_solved']}"
        for method in ("search", "greedy")
        if overlap.get(f"{method}_solved") is not None  # a moving split counts its own method only
    )
    return f"{overlap['role']}: {overlap['solved']} / {overlap['pixels']} px ({share:.1f} %){counts}"


class ProjectorTable(QTableWidget):
    """A read-only table of :func:`projector_row` per projector, refreshed 4 times a second."""

    def __init__(self, model, parent=None):
        super().__init__(0, len(COLUMNS), parent)
        self.model = model
        self.setHorizontalHeaderLabels(COLUMNS)
        self.setEditTriggers(QAbstractItemView.EditTrigger.NoEditTriggers)
        self.setSelectionMode(QAbstractItemView.SelectionMode.NoSelection)
        self.verticalHeader().setVisible(False)
        header = self.horizontalHeader()
        header.setSectionResizeMode(QHeaderView.ResizeMode.ResizeToContents)
        header.setStretchLastSection(True)
        self.timer = QTimer(self, interval=REFRESH_MS)
        self.timer.timeout.connect(self.refresh)
        self.timer.start()
        model.events.station.connect(lambda _: self.refresh())
        model.events.tracking.connect(lambda _: self.refresh())
        model.events.source.connect(lambda _: self.refresh())

    def refresh(self) -> None:
        names = list(self.model.projectors)
        self.setRowCount(len(names))
        for r, name in enumerate(names):
            row = projector_row(self.model, name)
            for c, text in enumerate(row):
                item = self.item(r, c)
                if item is None:
                    item = QTableWidgetItem()
                    item.setTextAlignment(
                        Qt.AlignmentFlag.AlignCenter
                        if c
                        else Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignVCenter
                    )
                    self.setItem(r, c, item)
                item.setText(text)
            self.item(r, len(COLUMNS) - 1).setToolTip(lut_text(self.model, name)[1])
            lost = self.item(r, 2)
            lost.setForeground(QColor(220, 40, 40) if row[2] == "TRACKING LOST" else self.palette().text().color())
        self.setFixedHeight(
            self.horizontalHeader().height()
            + sum(self.rowHeight(r) for r in range(len(names)))
            + 2 * self.frameWidth()
            + 2
        )
