"""The LUT measurement dialog: a :class:`MeasurementSession` run in a worker thread.

The dialog shows the patches on the projector through :class:`QtPatchDisplay`
(on the chosen screen) and reports progress: patches done / total, time per
patch, time left, the last reading's Y and the drift checks. Stop ends the
session after the patch in progress; Start on the same session directory
resumes it (the journal keeps every reading). Errors (instrument, journal,
parameters) are shown in the dialog.

The instrument and the session parameters are built as ``colorstation measure
lut`` builds them, with that command's helpers.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, fields, replace

from PyQt6.QtCore import pyqtSignal
from PyQt6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QDoubleSpinBox,
    QLabel,
    QLineEdit,
    QProgressBar,
    QSpinBox,
    QVBoxLayout,
)

from gui.dialogs.session import (
    InstrumentLink,
    MeasuringThread,
    SessionDialog,
    form,
    instrument_fields,
    screen_field,
    screen_value,
)
from gui.dialogs.uniformity import UniformityGrid, UniformityThread, summary_text
from gui.outputs.patch_display import QtPatchDisplay
from gui.outputs.spot_display import QtSpotDisplay

KINDS = {"lut": "spectral 3D LUT", "uniformity": "uniformity (spots across the image)"}


@dataclass(frozen=True)
class MeasureSetup(InstrumentLink):
    """What to measure; the names are those of ``colorstation measure lut``'s options.

    ``grid`` or ``nodes`` (percent list) picks the grid; ``screen`` the patch screen
    (``None``: the last one). ``kind`` ``uniformity`` measures spots on a ``lattice``
    on a wall at ``distance`` instead (``colorstation measure uniformity``), or on
    the registered wall of pose file ``wall_pose`` seen from ``projector_pose``
    (``None``: the scene's pose).
    """

    instrument: str
    session: str
    port: str | None = None
    grid: int | None = None
    nodes: str | None = None
    screen: int | None = None
    simulate: bool = False
    scene: str | None = None
    projector: str | None = None
    pixel: str | None = None
    repeat: int = 1
    drift_every: int = 0
    settle: float = 0.0
    patch_seconds: float = 0.0
    kind: str = "lut"
    lattice: str = "5x5"
    distance: float | None = None
    wall_pose: str | None = None
    projector_pose: str | None = None

    @classmethod
    def from_args(cls, args) -> MeasureSetup:
        return cls(**{f.name: getattr(args, f.name) for f in fields(cls) if hasattr(args, f.name)})

    def namespace(self) -> argparse.Namespace:
        return argparse.Namespace(**{f.name: getattr(self, f.name) for f in fields(self)})


class MeasureThread(MeasuringThread):
    """Builds the instrument and the session from a :class:`MeasureSetup` and runs it.

    Exactly one of ``succeeded(SessionResult)``, ``stopped(str)``, ``failed(str)`` is
    emitted at the end.
    """

    progressed = pyqtSignal(object)  # Progress
    drifted = pyqtSignal(object)  # DriftCheck
    reading = pyqtSignal(object)  # Reading

    def __init__(self, setup: MeasureSetup, display, parent=None):
        super().__init__(parent)
        self.setup, self.display = setup, display

    def _run(self):
        from colorstation.cli.measure import lut_session, session_parts

        args = self.setup.namespace()
        params, surface = session_parts(args)
        with lut_session(
            args,
            params,
            surface,
            display=self.display,
            on_reading=self.reading.emit,
            progress=self.progressed.emit,
            on_drift=self.drifted.emit,
        ) as session:
            return self.keep(session).run()


class MeasureWindow(SessionDialog):
    """Set up, run, stop and resume a LUT or uniformity measurement session."""

    def __init__(self, setup: MeasureSetup, parent=None):
        super().__init__(parent)
        what = "uniformity" if setup.kind == "uniformity" else "LUT"
        self.setWindowTitle(f"colorstation — measure {what}" + (f": {setup.projector}" if setup.projector else ""))
        self.setup = setup
        self.display: QtPatchDisplay | None = None
        self._build()

    def _build(self) -> None:
        s = self.setup
        self.instrument, self.port = instrument_fields(s.instrument, s.port)
        self.session_dir = QLineEdit(s.session)
        self.grid = QSpinBox(minimum=2, maximum=64, value=s.grid or 9)
        self.nodes = QLineEdit(s.nodes or "")
        self.nodes.setPlaceholderText("percent list, e.g. 0,5,18,50,100 (instead of the grid)")
        self.screen = screen_field(s.screen)
        self.simulate = QCheckBox("simulated projector and instrument")
        self.simulate.setChecked(s.simulate)
        self.kind = QComboBox()
        for key, text in KINDS.items():
            self.kind.addItem(text, key)
        self.kind.setCurrentIndex(list(KINDS).index(s.kind))
        self.lattice = QLineEdit(s.lattice)
        self.distance = QDoubleSpinBox(minimum=0.1, maximum=100.0, value=s.distance or 2.0, decimals=3)
        self.wall_pose = QLineEdit(s.wall_pose or "")
        self.wall_pose.setPlaceholderText("registered wall: pose JSON, z axis = normal (instead of the distance)")
        self.wall_pose.textChanged.connect(lambda text: self.distance.setEnabled(not text.strip()))
        self.distance.setEnabled(not s.wall_pose)
        fields = form(
            (
                ("Measure", self.kind),
                ("Instrument", self.instrument),
                ("Port", self.port),
                ("Session", self.session_dir),
                ("Grid nodes", self.grid),
                ("Nodes", self.nodes),
                ("Uniformity lattice", self.lattice),
                ("Wall distance", self.distance),
                ("Registered wall", self.wall_pose),
                ("Patch screen", self.screen),
                ("", self.simulate),
            )
        )
        self.bar = QProgressBar(minimum=0, maximum=100, value=0)
        self.patches, self.per_patch, self.left = QLabel("patches —"), QLabel("— per patch"), QLabel("— left")
        self.last_Y, self.drift = QLabel("last Y —"), QLabel("drift —")
        buttons = self.build_controls()
        layout = QVBoxLayout(self)
        layout.addLayout(fields)
        layout.addWidget(self.bar)
        for label in (self.patches, self.per_patch, self.left, self.last_Y, self.drift, self.status):
            layout.addWidget(label)
        self.report = UniformityGrid()
        self.report.hide()
        layout.addWidget(self.report)
        layout.addLayout(buttons)

    def current_setup(self) -> MeasureSetup:
        """The setup with the form's values."""
        nodes = self.nodes.text().strip() or None
        return replace(
            self.setup,
            instrument=self.instrument.currentText(),
            port=self.port.text().strip() or None,
            session=self.session_dir.text().strip(),
            grid=None if nodes else self.grid.value(),
            nodes=nodes,
            screen=screen_value(self.screen),
            simulate=self.simulate.isChecked(),
            kind=self.kind.currentData(),
            lattice=self.lattice.text().strip(),
            distance=None if self.wall_pose.text().strip() else self.distance.value(),
            wall_pose=self.wall_pose.text().strip() or None,
        )

    def start(self) -> None:
        """Start (or resume) the session in the worker thread."""
        if self.running():
            return
        setup = self.current_setup()
        if not setup.session:
            self.show_status("no session directory", error=True)
            return
        spots = setup.kind == "uniformity"
        kind = QtSpotDisplay if spots else QtPatchDisplay
        if type(self.display) is not kind or self.display.screen_index != setup.screen:
            if self.display is not None:
                self.display.close()
            self.display = (
                QtSpotDisplay(self._resolution(setup), setup.screen, self) if spots else kind(setup.screen, self)
            )
        self.result = None
        if spots:
            worker = UniformityThread(setup, self.display, self)
            worker.progressed.connect(self._on_spot)
            worker.aiming.connect(self._on_aim)
            worker.succeeded.connect(self._on_uniformity)
        else:
            worker = MeasureThread(setup, self.display, self)
            worker.progressed.connect(self._on_progress)
            worker.drifted.connect(self._on_drift)
            worker.reading.connect(self._on_reading)
            worker.succeeded.connect(self._on_success)
        self.start_button.setEnabled(False)
        self.stop_button.setEnabled(True)
        self.start_worker(worker, "measuring…")

    def stop(self) -> None:
        """Stop after the patch in progress."""
        if self.running():
            self.worker.request_stop()
            self.stop_button.setEnabled(False)
            self.show_status("stopping after this patch…")

    def release(self) -> None:
        if self.display is not None:
            self.display.close()

    def _on_progress(self, p) -> None:
        from colorstation.cli.measure import _duration

        self.bar.setMaximum(p.total)
        self.bar.setValue(p.done)
        self.patches.setText(f"patches {p.done} / {p.total}")
        self.per_patch.setText(f"{p.seconds_per_patch:.2f} s per patch (last {p.seconds_last:.2f} s)")
        self.left.setText(f"{_duration(p.seconds_left)} left")

    @staticmethod
    def _resolution(setup: MeasureSetup) -> tuple[int, int]:
        """The projector's image size, for placing the spot (the screen's when there is no scene)."""
        if setup.scene:
            from colorstation.errors import ColorstationError
            from colorstation.scene import load_scene

            try:
                scene = load_scene(setup.scene, require_measurements=False)
                spec = scene.projectors.get(setup.projector) or next(iter(scene.projectors.values()))
                return spec.intrinsics.width, spec.intrinsics.height
            except (ColorstationError, StopIteration):
                pass  # the session reports the scene's error itself
        return 1400, 1050

    def _on_spot(self, p) -> None:
        self.bar.setMaximum(p.total)
        self.bar.setValue(p.done)
        self.patches.setText(
            f"spots {p.done} / {p.total}: pixel ({p.spot.pixel[0]:.0f}, {p.spot.pixel[1]:.0f}), {p.spot.drive}"
        )

    def _on_aim(self, spot) -> None:
        self.left.setText(f"aim the instrument at the spot at pixel ({spot.pixel[0]:.0f}, {spot.pixel[1]:.0f})")

    def _on_uniformity(self, outcome) -> None:
        result, cells = outcome
        self.result = result
        self.bar.setMaximum(result.spots)
        self.bar.setValue(result.spots)
        self.report.set_cells(cells)
        self.report.show()
        self.show_status(
            f"done: {result.path} ({result.resumed_from} from earlier runs, {result.measured_now} now)\n"
            + summary_text(cells)
        )

    def _on_reading(self, reading) -> None:
        self.last_Y.setText(f"last Y {float(reading.XYZ[1]):.5g} cd/m² ({reading.status})")

    def _on_drift(self, d) -> None:
        self.drift.setText(
            f"drift after {d.after_patches} patches: white Y {d.Y:.5g} cd/m², "
            f"ΔY {d.delta_Y_percent:+.3f} %, Δxy {d.delta_xy:.5f}"
        )

    def _on_success(self, result) -> None:
        self.result = result
        self.bar.setMaximum(result.patches)
        self.bar.setValue(result.patches)
        self.patches.setText(f"patches {result.patches} / {result.patches}")
        lines = [f"done: {result.path} ({result.resumed_from} from earlier runs, {result.measured_now} now)"]
        self.show_status("\n".join(lines + [f"warning: {w}" for w in result.warnings]))
