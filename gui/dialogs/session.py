"""What the measurement dialogs share: a session on a worker thread, Start/Stop/Resume, closing.

:class:`SessionThread` runs a subclass's ``_run()`` off the UI thread and
ends with exactly one of ``succeeded(result)``, ``stopped(message)`` or
``failed(message)``: a worker must never take the application down, and a
stop or an instrument error is news for the dialog, not a traceback. What
the session warns for the user (:class:`JournalWarning`: a journal repaired
or read without checksums; :class:`SceneWarning`) comes as ``warned(message)``
while it runs, and the dialog keeps it in its status area until the next run.
:class:`MeasuringThread` is one around a journaled measuring session (LUT,
uniformity, room light) that Stop asks to end after the reading in progress.
:class:`SessionDialog` holds the worker, the status line and the close
rule: a running session may be waiting for the UI thread (a patch or an
aiming marker on the projector), so closing stops it first and the dialog
closes once it has ended.
"""

from __future__ import annotations

import traceback
import warnings
from dataclasses import dataclass

from PyQt6.QtCore import QThread, pyqtSignal
from PyQt6.QtWidgets import QComboBox, QDialog, QFormLayout, QHBoxLayout, QLabel, QLineEdit, QPushButton, QSpinBox

from colorstation.errors import ColorstationError, JournalWarning, SceneWarning
from colorstation.instruments.models import MODELS


@dataclass(frozen=True, kw_only=True)
class InstrumentLink:
    """How a dialog's session talks to its instrument: the options of ``add_connection_arguments``,
    by their names (``driver_options`` reads them). A setup dataclass of a dialog extends it."""

    timeout: float | None = None
    baud: int | None = None
    spotread: str | None = None
    spotread_mode: str = "emissive"
    eol: str | None = None


class SessionThread(QThread):
    """A session run by ``_run()``; its result or why it ended comes as a signal.

    Subclasses give ``_run()`` (the session; its return value is the result)
    and ``stop_exceptions()`` (the exception classes that mean "stopped on request").
    """

    succeeded = pyqtSignal(object)
    stopped = pyqtSignal(str)
    failed = pyqtSignal(str)
    warned = pyqtSignal(str)

    #: The warnings a dialog shows; others keep Python's form on stderr.
    SHOWN = (JournalWarning, SceneWarning)

    def run(self) -> None:
        # catch_warnings restores the filters and showwarning when the session ends; the queued
        # warned() signals reach the UI thread before the end signal emitted after them
        with warnings.catch_warnings():
            for category in self.SHOWN:
                warnings.simplefilter("always", category)  # a second resume of one journal warns again
            self._show_elsewhere, warnings.showwarning = warnings.showwarning, self._show_warning
            self._end()

    def _show_warning(self, message, category, filename, lineno, file=None, line=None) -> None:
        """``warnings.showwarning`` while the session runs: the dialog's categories go to ``warned``."""
        if issubclass(category, self.SHOWN):
            self.warned.emit(str(message))
        else:
            self._show_elsewhere(message, category, filename, lineno, file, line)

    def _end(self) -> None:
        """Run the session and emit the signal that ends it."""
        stop = self.stop_exceptions()
        try:
            self.succeeded.emit(self._run())
        except stop as exc:
            self.stopped.emit(str(exc))
        except (ColorstationError, OSError) as exc:
            self.failed.emit(str(exc))
        except Exception as exc:  # a worker thread must not take the application down
            traceback.print_exc()
            self.failed.emit(f"internal error, see the terminal: {type(exc).__name__}: {exc}")


class MeasuringThread(SessionThread):
    """A :class:`SessionThread` around a journaled measuring session, kept by :meth:`keep`.

    A Stop that comes before the session exists (while the instrument is opened) applies
    once it is kept; the session then ends with ``SessionStopped``.
    """

    def __init__(self, parent=None):
        super().__init__(parent)
        self.session = None
        self._stop_requested = False

    def keep(self, session):
        """Hold ``session`` for :meth:`request_stop` (passing on a Stop asked earlier); returns it."""
        self.session = session
        if self._stop_requested:
            session.request_stop()
        return session

    def request_stop(self) -> None:
        self._stop_requested = True
        if self.session is not None:
            self.session.request_stop()

    def stop_exceptions(self):
        from colorstation.measure.session import SessionStopped

        return (SessionStopped,)


class SessionDialog(QDialog):
    """A dialog that runs a :class:`SessionThread`.

    Subclasses build ``self.status``, ``self.start_button`` and ``self.stop_button``
    with :meth:`build_controls`, and give ``start()``, ``stop()`` (ask the running
    session to end) and ``release()`` (hide what it shows on the projector).
    """

    def __init__(self, parent=None):
        super().__init__(parent)
        self.worker: SessionThread | None = None
        self.result = None
        self.warnings: list[str] = []
        self._close_when_done = False

    def build_controls(self, *first) -> QHBoxLayout:
        """``self.status`` (word-wrapped), Start and Stop (off until a run) and their row: ``first``
        (e.g. Open report) on the left, Start and Stop on the right."""
        self.status = QLabel("")
        self.status.setWordWrap(True)
        self.start_button, self.stop_button = QPushButton("Start"), QPushButton("Stop")
        self.stop_button.setEnabled(False)
        self.start_button.clicked.connect(self.start)
        self.stop_button.clicked.connect(self.stop)
        row = QHBoxLayout()
        for widget in first:
            row.addWidget(widget)
        row.addStretch(1)
        row.addWidget(self.start_button)
        row.addWidget(self.stop_button)
        return row

    def running(self) -> bool:
        return self.worker is not None and self.worker.isRunning()

    def start_worker(self, worker: SessionThread, status: str) -> None:
        """Run ``worker``: its end and its warnings go to the status line, its end to :meth:`finish`."""
        self.worker = worker
        self.warnings = []
        worker.warned.connect(self._on_warned)
        worker.stopped.connect(lambda message: self.show_status(f"{message} — Start resumes"))
        worker.failed.connect(lambda message: self.show_status(message, error=True))
        worker.finished.connect(self.finish)
        self.show_status(status)
        worker.start()

    def request_stop(self, session, what: str) -> None:
        """While running, ask ``session`` (the worker, or what it waits on) to stop after the
        ``what`` in progress; Stop is disabled until the worker has ended."""
        if self.running():
            session.request_stop()
            self.stop_button.setEnabled(False)
            self.show_status(f"stopping after this {what}…")

    def show_status(self, text: str, error: bool = False) -> None:
        """Show ``text``, then a ``warning: ...`` line for each of this run's warnings ``text`` lacks."""
        self.status.setStyleSheet("color: #d33;" if error else "")
        lines = [text] if text else []
        self.status.setText("\n".join(lines + [f"warning: {w}" for w in self.warnings if w not in text]))

    def _on_warned(self, message: str) -> None:
        if message not in self.warnings:
            self.warnings.append(message)
            self.show_status(self.status.text(), error=bool(self.status.styleSheet()))

    def finish(self) -> None:
        """The worker has ended: Start resumes an unfinished session; a pending close happens now."""
        self.worker.wait()  # finished() comes just before the thread ends: let it end
        self.start_button.setText("Resume" if self.result is None else "Start")
        self.start_button.setEnabled(True)
        self.stop_button.setEnabled(False)
        self.release()
        if self._close_when_done:
            self.reject()

    def reject(self) -> None:
        """Esc or closing the window (QDialog's closeEvent comes here): a running session is
        stopped first and the dialog closes once it has ended."""
        if self.running():
            self._close_when_done = True
            self.stop()
            return
        self.release()
        super().reject()


def instrument_fields(model: str | None, port: str | None) -> tuple[QComboBox, QLineEdit]:
    """The instrument model picker (``model``, default the first model) and the port field."""
    instrument = QComboBox()
    instrument.addItems(list(MODELS))
    instrument.setCurrentText(model or next(iter(MODELS)))
    return instrument, QLineEdit(port or "")


def screen_field(screen: int | None) -> QSpinBox:
    """The screen index of the projector's output, −1 shown as "last screen" (``None``)."""
    field = QSpinBox(minimum=-1, maximum=16, value=-1 if screen is None else screen)
    field.setSpecialValueText("last screen")
    return field


def screen_value(field: QSpinBox) -> int | None:
    """The screen :func:`screen_field` holds (``None``: the last one)."""
    return None if field.value() < 0 else field.value()


def form(rows) -> QFormLayout:
    """A form of (label, widget) rows."""
    layout = QFormLayout()
    for label, widget in rows:
        layout.addRow(label, widget)
    return layout
