"""The ΔE validation dialog: ``colorstation validate`` run in a worker thread, aimed on the projector.

The worker runs :func:`colorstation.validation.run.validate` with a
:class:`~gui.dialogs.aimer.QtAimer`, which gets the solved image to show
from ``validate``'s ``on_plan`` before the first reading: each point is marked on the
projector's full-screen image and the dialog says where it is; Measure
(Space) removes the marker and takes the reading. The dialog shows points
done / total, the last point's ΔE and the running mean and maximum of the
in-gamut points, and at the end the report's verdict and a button that opens
``report.html``. Stop ends before the next reading; Start on the same output
directory resumes (the validation journal). Errors are shown in the dialog.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from PyQt6.QtCore import QUrl, pyqtSignal
from PyQt6.QtGui import QDesktopServices, QKeySequence
from PyQt6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QLabel,
    QLineEdit,
    QProgressBar,
    QPushButton,
    QSpinBox,
    QVBoxLayout,
)

from colorstation.vocabulary import OUT_OF_GAMUT
from gui.dialogs.aimer import QtAimer, ValidationStopped
from gui.dialogs.session import (
    InstrumentLink,
    SessionDialog,
    SessionThread,
    form,
    instrument_fields,
    screen_field,
    screen_value,
)


@dataclass(frozen=True)
class ValidateSetup(InstrumentLink):
    """What to validate; the names are those of ``colorstation validate``'s options.

    ``scene`` is the scene TOML, ``out`` the output (and journal) directory,
    ``screen`` the projector's screen index (``None``: the last one);
    ``simulate`` reads the projector simulator in-process instead of
    ``instrument`` on ``port``; ``pause`` makes a simulated run wait for
    Measure at each point as a real one does; ``pose`` (a Pose, ``None``: the
    scene's) and ``lightness`` (S_g, A_g) are what the review shows.
    """

    scene: str
    variant: str
    projector: str
    out: str
    instrument: str | None = None
    port: str | None = None
    simulate: bool = False
    pause: bool = False
    points: int = 24
    metric: str = "de76"
    out_of_gamut: str = "black"
    screen: int | None = None
    pose: Any = None
    lightness: tuple[float, float] = (1.0, 0.0)

    @classmethod
    def from_args(cls, args) -> ValidateSetup:
        """From ``colorstation validate-gui``'s options (without ``--out``: :func:`default_out`)."""
        values = {f.name: getattr(args, f.name) for f in fields(cls) if getattr(args, f.name, None) is not None}
        values.setdefault("out", default_out(args.scene, args.variant, args.projector))
        return cls(**values)


def default_out(scene: str, variant: str, projector: str) -> str:
    """The output directory when none is given: ``validation-VARIANT-PROJECTOR`` next to the ``scene`` file."""
    return str(Path(scene).parent / f"validation-{variant}-{projector}")


class ValidateThread(SessionThread):
    """Runs one validation of ``setup`` aimed by ``aimer``; ``station`` (a loaded
    :class:`colorstation.station.Station` of ``setup.scene``, or ``None``) is reused.

    ``measured(point, done, total, delta_E, vs_predicted)`` follows each reading;
    exactly one of ``succeeded(ValidationResult)``, ``stopped(str)``, ``failed(str)`` ends it.
    """

    measured = pyqtSignal(object, int, int, float, bool)

    def __init__(self, setup: ValidateSetup, aimer: QtAimer, station=None, parent=None):
        super().__init__(parent)
        self.setup, self.aimer, self.station = setup, aimer, station

    def stop_exceptions(self):
        return (ValidationStopped,)

    def _run(self):
        from colorstation.cli.instrument import driver_options
        from colorstation.instruments.base import open_instrument
        from colorstation.station import Station
        from colorstation.validation.criteria import metric_name
        from colorstation.validation.plan import ValidationError
        from colorstation.validation.run import simulated_instrument, validate
        from gui.model.imaging import drive_image

        s = self.setup
        if not s.simulate and not (s.instrument and s.port):
            raise ValidationError(
                "no instrument port", key="--port", expected="an instrument and its port, or Simulate"
            )
        if not s.out:
            raise ValidationError("no output directory", key="--out", expected="a directory for the report")
        if self.station is None:
            self.station = Station(s.scene)
        if s.simulate:
            instrument, inner, _ = simulated_instrument(self.station.scene, projector=s.projector)  # in-process
        else:
            instrument = open_instrument(
                s.instrument, s.port, timeout_s=s.timeout, **driver_options(s.instrument, s)
            )  # the setup has the CLI's names
            inner = None
        scene, metric = self.station.scene, metric_name(s.metric)

        def progress(point, reading, done: int, total: int) -> None:
            from colorstation.validation.report import evaluate_points

            row = evaluate_points([point], {point.index: reading}, scene.observer, scene.white.XYZ_n, metric)[0]
            outside = row["gamut"] == "out_of_gamut"  # judged against the engine's prediction
            self.measured.emit(point, done, total, row["delta_E_predicted" if outside else "delta_E"], outside)

        return validate(
            self.station,
            s.variant,
            s.projector,
            s.out,
            instrument,
            self.aimer,
            points=s.points,
            metric=s.metric,
            out_of_gamut=s.out_of_gamut,
            simulate=s.simulate,
            progress=progress,
            pose=s.pose,
            lightness=s.lightness,
            on_plan=lambda frame, _: self.aimer.prepare(s.projector, drive_image(frame), inner, s.pause),
        )


class ValidateWindow(SessionDialog):
    """Set up, run, stop and resume a ΔE validation of ``setup``; ``station``, when given,
    is the already loaded station of ``setup.scene`` (else it is loaded on Start)."""

    def __init__(self, setup: ValidateSetup, station=None, parent=None):
        super().__init__(parent)
        self.setWindowTitle(f"colorstation — validate ΔE: {setup.variant} on {setup.projector}")
        self.setup, self.station = setup, station
        self.aimer: QtAimer | None = None
        self._deltas: list[float] = []
        self._build()

    def _build(self) -> None:
        s = self.setup
        self.instrument, self.port = instrument_fields(s.instrument, s.port)
        self.simulate = QCheckBox("simulated projector and instrument")
        self.simulate.setChecked(s.simulate)
        self.pause = QCheckBox("pause on each point (simulated)")
        self.pause.setChecked(s.pause)
        self.points = QSpinBox(minimum=1, maximum=500, value=s.points)
        self.metric = QComboBox()
        self.metric.addItems(["de76", "de2000"])
        self.metric.setCurrentText(s.metric)
        self.out_of_gamut = QComboBox()
        self.out_of_gamut.addItems(list(OUT_OF_GAMUT))
        self.out_of_gamut.setCurrentText(s.out_of_gamut)
        self.out_dir = QLineEdit(s.out)
        self.screen = screen_field(s.screen)
        self._fields = (
            ("Instrument", self.instrument),
            ("Port", self.port),
            ("", self.simulate),
            ("", self.pause),
            ("Points", self.points),
            ("Metric", self.metric),
            ("Out of gamut", self.out_of_gamut),
            ("Output directory", self.out_dir),
            ("Projector screen", self.screen),
        )
        self.where = QLabel("—")
        self.where.setWordWrap(True)
        self.measure_button = QPushButton("Measure (Space)")
        self.measure_button.setShortcut(QKeySequence("Space"))
        self.measure_button.setEnabled(False)
        self.measure_button.clicked.connect(self.measure)
        self.bar = QProgressBar(minimum=0, maximum=100, value=0)
        self.done_label, self.last_label, self.stats_label = QLabel("points —"), QLabel("last ΔE —"), QLabel("")
        self.verdict = QLabel("")
        self.report_button = QPushButton("Open report")
        self.report_button.setEnabled(False)
        self.report_button.clicked.connect(self.open_report)
        buttons = self.build_controls(self.report_button)
        layout = QVBoxLayout(self)
        layout.addLayout(form(self._fields))
        layout.addWidget(self.where)
        layout.addWidget(self.measure_button)
        layout.addWidget(self.bar)
        for label in (self.done_label, self.last_label, self.stats_label, self.status, self.verdict):
            layout.addWidget(label)
        layout.addLayout(buttons)

    def current_setup(self) -> ValidateSetup:
        """The setup with the form's values."""
        return replace(
            self.setup,
            instrument=self.instrument.currentText(),
            port=self.port.text().strip() or None,
            simulate=self.simulate.isChecked(),
            pause=self.pause.isChecked(),
            points=self.points.value(),
            metric=self.metric.currentText(),
            out_of_gamut=self.out_of_gamut.currentText(),
            out=self.out_dir.text().strip(),
            screen=screen_value(self.screen),
        )

    def start(self) -> None:
        """Start (or resume) the validation in the worker thread."""
        if self.running():
            return
        setup = self.current_setup()
        if self.aimer is None or self.aimer.screen_index != setup.screen:
            if self.aimer is not None:
                self.aimer.close()
            self.aimer = QtAimer(setup.screen, self)
            self.aimer.aiming.connect(self._on_aiming)
            self.aimer.waiting.connect(self.measure_button.setEnabled)
        self.result, self._deltas = None, []
        self.verdict.clear()
        self.report_button.setEnabled(False)
        worker = ValidateThread(setup, self.aimer, self.station, self)
        worker.measured.connect(self._on_measured)
        worker.succeeded.connect(self._on_success)
        self.aimer.rearm()
        self._set_running(True)
        self.start_worker(worker, "solving the variant and choosing the points…")

    def _set_running(self, on: bool) -> None:
        # the form is locked during a run: Space must reach Measure, not a field
        for _, widget in self._fields:
            widget.setEnabled(not on)
        self.start_button.setEnabled(not on)
        self.stop_button.setEnabled(on)

    def measure(self) -> None:
        """The instrument is aimed: remove the marker and take the reading."""
        if self.aimer is not None and self.measure_button.isEnabled():
            self.measure_button.setEnabled(False)
            self.aimer.measure()

    def stop(self) -> None:
        """Stop after the reading in progress (or now, while waiting for Measure)."""
        self.request_stop(self.aimer, "reading")

    def open_report(self) -> None:
        if self.result is not None:
            QDesktopServices.openUrl(QUrl.fromLocalFile(str(Path(self.result.paths["report.html"]).resolve())))

    def _on_aiming(self, point, done: int, total: int) -> None:
        x, y, z = point.point
        L, a, b = point.nominal_Lab
        self.where.setText(
            f"point {point.index} ({done + 1} of {total}): pixel {point.pixel[0]}, {point.pixel[1]} · "
            f"({x:.4f}, {y:.4f}, {z:.4f}) on {point.material} ({point.gamut.replace('_', ' ')}) · "
            f"nominal L*a*b* {L:.1f} {a:.1f} {b:.1f}"
        )
        self.show_status("aim the instrument at the marker, then Measure" if self.aimer.pause else "measuring…")
        self.bar.setMaximum(total)
        self.bar.setValue(done)

    def _on_measured(self, point, done: int, total: int, delta: float, vs_predicted: bool) -> None:
        self.bar.setValue(done)
        self.done_label.setText(f"points {done} / {total}")
        self.last_label.setText(
            f"last ΔE {delta:.2f} (point {point.index}, "
            + ("out of gamut: vs predicted)" if vs_predicted else "vs nominal)")
        )
        if not vs_predicted:
            self._deltas.append(delta)
        if self._deltas:
            self.stats_label.setText(
                f"in gamut this run: mean ΔE {sum(self._deltas) / len(self._deltas):.2f}, "
                f"max {max(self._deltas):.2f} ({len(self._deltas)} points)"
            )

    def _on_success(self, result) -> None:
        self.result = result
        report, outcome = result.report, result.outcome
        stats = report["statistics"]["in_gamut"]
        total = len(report["points"])
        self.bar.setMaximum(total)
        self.bar.setValue(total)
        self.done_label.setText(
            f"points {total} / {total} ({outcome.resumed_from} from earlier runs, {outcome.measured_now} now)"
        )
        if stats["mean"] is not None:
            self.stats_label.setText(
                f"in gamut: mean {report['metric_label']} {stats['mean']:.2f}, "
                f"max {stats['max']:.2f} ({stats['count']} points)"
            )
        passed = report["result"]["passed"]
        self.verdict.setStyleSheet("color: #3a3; font-weight: bold;" if passed else "color: #d33; font-weight: bold;")
        self.verdict.setText(("passed" if passed else "failed") + ": " + " · ".join(report["result"]["lines"]))
        self.show_status(f"report: {result.paths['report.html']}")
        self.report_button.setEnabled(True)

    def finish(self) -> None:
        self.station = self.worker.station  # loaded once, reused by a resume
        self._set_running(False)
        self.measure_button.setEnabled(False)
        super().finish()

    def release(self) -> None:
        if self.aimer is not None:
            self.aimer.close()
