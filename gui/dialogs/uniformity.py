"""The uniformity session in the measurement dialog, and the uniformity report as a grid.

:class:`UniformityThread` runs :class:`colorstation.measure.uniformity_session.UniformitySession`
off the UI thread, built from a :class:`gui.dialogs.measure.MeasureSetup` with
the helpers of ``colorstation measure uniformity`` (same parameters, same
journal: a session started on the command line resumes here and back). The
spots go to the projector's screen through :class:`gui.outputs.spot_display.QtSpotDisplay`;
with ``simulate`` they also light the simulated instrument.

:class:`UniformityGrid` shows the report's cells (DisplayCAL style): the
lattice as a grid, each cell its luminance share, ΔY %, Δxy and ΔE*ab against
the reference pixel, green when it passes, amber when it warns.
:class:`UniformityReportDialog` opens it for any uniformity file.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from PyQt6.QtCore import pyqtSignal
from PyQt6.QtGui import QColor
from PyQt6.QtWidgets import QDialog, QLabel, QTableWidget, QTableWidgetItem, QVBoxLayout

from gui.dialogs.session import MeasuringThread

PASS_COLOUR = QColor(200, 235, 200)
WARN_COLOUR = QColor(250, 220, 160)
REFERENCE_COLOUR = QColor(200, 220, 250)


class _Both:
    """The spot on the screen and on the simulated instrument."""

    def __init__(self, *displays):
        self.displays = displays

    def show_spot(self, pixel, rgb) -> None:
        for display in self.displays:
            display.show_spot(pixel, rgb)


class UniformityThread(MeasuringThread):
    """Runs the uniformity session of a MeasureSetup; ``succeeded`` carries (result, cells)."""

    progressed = pyqtSignal(object)  # UniformityProgress
    aiming = pyqtSignal(object)  # Spot: the operator aims the instrument at it

    def __init__(self, setup, display, parent=None):
        super().__init__(parent)
        self.setup, self.display = setup, display

    def _run(self):
        from colorstation.cli.instrument import driver_options
        from colorstation.cli.measure_uniformity import session_parts, simulated_spots, write_uniformity_report
        from colorstation.instruments.base import open_instrument
        from colorstation.measure.uniformity_session import UniformitySession

        s = self.setup
        args = argparse.Namespace(**{**vars(s.namespace()), "instrument": s.instrument})
        params, spec = session_parts(args)
        options = driver_options(params.instrument, args)
        simulator, display, port = None, self.display, s.port
        if s.simulate:
            simulator, sim_display, port, sim_options = simulated_spots(params, spec)
            options.update(sim_options)
            display = _Both(self.display, sim_display)
        try:
            instrument = open_instrument(params.instrument, port, timeout_s=s.timeout, **options)
            session = UniformitySession(
                s.session, params, instrument, display, aim=self.aiming.emit, progress=self.progressed.emit
            )
            result = self.keep(session).run()
        finally:
            if simulator is not None:
                simulator.stop()
        title = f"Uniformity of {spec.name}"
        cells = write_uniformity_report(result.path, Path(s.session), params.measurement_pixel, title, quiet=True)
        return result, cells


class UniformityGrid(QTableWidget):
    """The report's cells as a read-only grid (rows: v, columns: u of the projector's image)."""

    def set_cells(self, cells) -> None:
        from colorstation.measure.uniformity_report import grid

        rows = grid(cells)
        self.clear()
        self.setRowCount(len(rows))
        self.setColumnCount(len(rows[0]) if rows else 0)
        for r, row in enumerate(rows):
            for c, cell in enumerate(row):
                if cell is None:
                    continue
                mark = "reference" if cell.reference else ("pass" if cell.passed else "warn")
                item = QTableWidgetItem(
                    f"{cell.Y_percent:.1f} %\nΔY {cell.delta_Y_percent:+.1f} %\n"
                    f"Δxy {cell.delta_xy:.4f}\nΔE*ab {cell.delta_E:.2f}\n{mark}"
                )
                item.setBackground(
                    REFERENCE_COLOUR if cell.reference else (PASS_COLOUR if cell.passed else WARN_COLOUR)
                )
                item.setToolTip(
                    f"pixel ({cell.pixel[0]:.1f}, {cell.pixel[1]:.1f}), xy {cell.xy[0]:.4f} {cell.xy[1]:.4f}"
                )
                self.setItem(r, c, item)
        self.setHorizontalHeaderLabels([f"u {c.pixel[0]:.0f}" if c else "" for c in (rows[0] if rows else [])])
        self.setVerticalHeaderLabels([f"v {next(c for c in row if c).pixel[1]:.0f}" for row in rows])
        self.resizeColumnsToContents()
        self.resizeRowsToContents()
        self.setEditTriggers(QTableWidget.EditTrigger.NoEditTriggers)


def summary_text(cells) -> str:
    from colorstation.measure.uniformity_report import PASS_DELTA_E, PASS_DELTA_Y, summary

    s = summary(cells)
    verdict = "PASS" if s["pass"] else "WARN"
    return (
        f"{verdict}: {s['passed']} of {s['cells']} cells within ΔY ±{PASS_DELTA_Y:g} % and ΔE*ab ≤ {PASS_DELTA_E:g}; "
        f"darkest {s['min_Y_percent']:.1f} %, largest ΔE*ab {s['max_delta_E']:.2f}"
    )


class UniformityReportDialog(QDialog):
    """The uniformity report of a file (``colorstation measure uniformity-report`` in a window)."""

    def __init__(self, path: str | Path, reference=None, parent=None):
        super().__init__(parent)
        from colorstation.cli.measure_uniformity import file_measurement_pixel
        from colorstation.io.uniformity import load_uniformity
        from colorstation.measure.uniformity_report import uniformity_cells

        reference = file_measurement_pixel(path) if reference is None else reference
        self.setWindowTitle(f"colorstation — uniformity: {Path(path).name}")
        self.cells = uniformity_cells(load_uniformity(path), reference)
        self.grid = UniformityGrid()
        self.grid.set_cells(self.cells)
        self.summary = QLabel(summary_text(self.cells))
        self.summary.setWordWrap(True)
        layout = QVBoxLayout(self)
        layout.addWidget(self.summary)
        layout.addWidget(self.grid)
        self.resize(760, 560)
