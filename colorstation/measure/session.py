"""Journaled, resumable measurement of a projector's spectral 3D LUT.

A session lives in a directory: ``journal.jsonl`` (see
:mod:`colorstation.measure.journal`) holds a header with the session's
parameters, then one record per reading, each fsync'd before the next patch
is shown. Running the session again on the same directory resumes it: the
parameters are checked against the header and patches already journaled are
not measured again. Once every node has its readings the session writes
``measurement.ti3`` atomically with :func:`colorstation.io.ti3.write_lut`:
one row per grid node, repeats averaged.

Journal records: ``header`` (``format``, ``version``, ``params``),
``reading`` (``role`` ``patch`` | ``drift``, ``node`` grid indices or null,
``rgb`` 0…1, ``request``, ``t``, ``reading`` as :meth:`Reading.to_json`),
``remeasure`` (``request``, ``nodes``) and ``finished`` (``file``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from colorstation.errors import MeasurementError
from colorstation.instruments.base import Instrument, Reading, model_info
from colorstation.measure.journal import Journal
from colorstation.measure.plan import DriftCheck, SessionParams, SessionState, drift_checks

JOURNAL_NAME = "journal.jsonl"
RESULT_NAME = "measurement.ti3"
FORMAT = "colorstation-measure-journal"
VERSION = 1
WHITE = np.ones(3)


class PatchDisplay(Protocol):
    """Shows a full-field patch on the projector (the GUI's full-screen window implements it)."""

    def show(self, rgb: np.ndarray) -> None:
        """Display drive values ``rgb`` (3,) 0…1 and return once they are on screen."""


class NullDisplay:
    """A display that shows nothing (something else drives the projector)."""

    def show(self, rgb: np.ndarray) -> None:
        return None


@dataclass(frozen=True)
class Progress:
    """After each patch: patches done of total, the patch, and timing in seconds."""

    done: int
    total: int
    rgb: tuple[float, float, float]
    seconds_last: float
    seconds_per_patch: float
    seconds_left: float


class SessionStopped(MeasurementError):
    """:meth:`MeasurementSession.request_stop` was called; the journal holds every reading taken."""


class StoppableSession:
    """A journaled session that another thread may stop between readings (LUT, uniformity, room light)."""

    def __init__(self) -> None:
        self._stop = threading.Event()

    def request_stop(self) -> None:
        """Ask a running session (in another thread) to stop after the reading in progress."""
        self._stop.set()

    def _stop_point(self, journal: Journal, done: int, total: int, what: str) -> None:
        """Raise :class:`SessionStopped` here if a stop was asked (``what``: e.g. "patches measured")."""
        if self._stop.is_set():
            raise SessionStopped(
                f"stopped with {done} of {total} {what}",
                file=journal.path,
                expected="the same session run again to resume",
            )


@dataclass(frozen=True)
class SessionResult:
    """A finished session: the .ti3 written, what this run did, the drift seen."""

    path: Path
    patches: int
    measured_now: int
    resumed_from: int
    drift: tuple[DriftCheck, ...]
    warnings: tuple[str, ...]


class MeasurementSession(StoppableSession):
    """Measure (or resume measuring) a LUT grid into a session directory.

    Parameters
    ----------
    directory : str or Path
    params : SessionParams
    instrument : Instrument
        Not connected yet; the session connects it only if there is
        something to measure, and closes it when done or interrupted.
    display : PatchDisplay, optional
        Shows each patch (default :class:`NullDisplay`).
    progress : callable(Progress), optional
    on_drift : callable(DriftCheck), optional
    settle_s : float
        Wait after showing a patch before measuring it.
    """

    def __init__(
        self,
        directory: str | Path,
        params: SessionParams,
        instrument: Instrument,
        display: PatchDisplay | None = None,
        *,
        progress: Callable[[Progress], None] | None = None,
        on_drift: Callable[[DriftCheck], None] | None = None,
        settle_s: float = 0.0,
    ):
        self.directory = Path(directory)
        self.params = params
        self.instrument = instrument
        self.display = display or NullDisplay()
        self.progress = progress
        self.on_drift = on_drift
        self.settle_s = settle_s
        self.dropped: str | None = None
        super().__init__()

    def _start(self, journal: Journal) -> SessionState:
        header = journal.header(FORMAT, VERSION, self.params.to_json(), "measurement")
        if header is None:
            return SessionState(self.params)
        try:
            stored = SessionParams.from_json(header["params"]).to_json()
        except (KeyError, TypeError, ValueError):
            raise MeasurementError(
                "journal header has no valid session parameters",
                file=journal.path,
                key="line 1",
                expected="a header written by colorstation",
            ) from None
        wanted = self.params.to_json()
        differ = [k for k in SessionParams.IDENTITY if stored.get(k) != wanted.get(k)]
        if differ:
            details = "; ".join(f"{k}: session has {stored.get(k)!r}, asked {wanted.get(k)!r}" for k in differ)
            raise MeasurementError(
                f"session was started with other parameters ({details})",
                file=journal.path,
                expected="the same grid, instrument, repeat and projector, or a new --session",
            )
        return SessionState.from_records(self.params, journal.records, str(journal.path), journal.lines)

    def _record(self, journal: Journal, role: str, node, rgb, request: int, reading: Reading) -> None:
        node = None if node is None else list(node)
        journal.append_reading(reading, role=role, node=node, rgb=[float(x) for x in rgb], request=request)

    def _drift(self, journal: Journal, state: SessionState) -> None:
        self.display.show(WHITE)
        if self.settle_s:
            time.sleep(self.settle_s)
        reading = self.instrument.measure()
        self._record(journal, "drift", None, WHITE, 0, reading)
        state.drift.append((state.patch_readings, reading))
        state.since_drift = 0
        if self.on_drift is not None:
            self.on_drift(drift_checks(state)[-1])

    def run(self, remeasure=()) -> SessionResult:
        """Measure what is missing (plus ``remeasure`` nodes), then write the .ti3."""
        with Journal(self.directory / JOURNAL_NAME, FORMAT, announce=False) as journal:  # result.warnings say it
            self.dropped = journal.dropped
            state = self._start(journal)
            nodes = tuple(tuple(int(i) for i in node) for node in remeasure)
            if nodes and (state.last_request is None or state.last_request[1] != nodes):
                request = (state.last_request[0] if state.last_request else 0) + 1
                journal.append({"type": "remeasure", "request": request, "nodes": [list(n) for n in nodes]})
                state.last_request = (request, nodes)
                state.request_of.update({node: request for node in nodes})
            pending = state.pending()
            total = len(self.params.patches())
            resumed_from = total - len(pending)
            if pending:
                self._measure(journal, state, pending, total)
            return self._finish(journal, state, total, len(pending), resumed_from)

    def _measure(self, journal: Journal, state: SessionState, pending, total: int) -> None:
        every = self.params.drift_every
        durations: list[float] = []
        with self.instrument:
            if every and not state.drift:
                self._drift(journal, state)
            for k, (node, needed) in enumerate(pending):
                self._stop_point(journal, total - len(pending) + k, total, "patches measured")
                if every and state.since_drift >= every * self.params.repeat:
                    self._drift(journal, state)
                start = time.monotonic()
                rgb = self.params.rgb(node)
                self.display.show(rgb)
                if self.settle_s:
                    time.sleep(self.settle_s)
                request = state.request_of.get(node, 0)
                for _ in range(needed):
                    reading = self.instrument.measure()
                    self._record(journal, "patch", node, rgb, request, reading)
                    state.readings.setdefault((node, request), []).append(reading)
                    state.patch_readings += 1
                    state.since_drift += 1
                durations.append(time.monotonic() - start)
                if self.progress is not None:
                    mean = float(np.mean(durations))
                    left = len(pending) - k - 1
                    self.progress(
                        Progress(total - left, total, tuple(float(x) for x in rgb), durations[-1], mean, mean * left)
                    )
            if every and state.since_drift:
                self._drift(journal, state)

    def _finish(
        self, journal: Journal, state: SessionState, total: int, measured: int, resumed_from: int
    ) -> SessionResult:
        from colorstation.io.ti3 import write_lut

        rgb, radiance, XYZ, keywords, warnings = assemble(state)
        path = self.directory / RESULT_NAME
        write_lut(path, rgb, radiance, XYZ, keywords)
        journal.finish(RESULT_NAME)
        if self.dropped:
            warnings.insert(0, f"journal repaired: {self.dropped}")
        return SessionResult(path, total, measured, resumed_from, tuple(drift_checks(state)), tuple(warnings))


def assemble(state: SessionState):
    """The rows of the result: one per node, C order, repeats averaged.

    Returns
    -------
    rgb (n, 3) 0…1, radiance (n, n_λ) W sr⁻¹ m⁻² nm⁻¹ on the working shape,
    XYZ (n, 3) cd/m², keywords (dict[str, str]), warnings (list of str)
    """
    params = state.params
    rgb, radiance, XYZ, spread, flagged = [], [], [], [], []
    for node in params.patches():
        readings = state.current(node)[: params.repeat]
        if len(readings) < params.repeat:
            raise MeasurementError(
                f"node {node} has {len(readings)} of {params.repeat} readings", expected="a complete session"
            )
        rgb.append(params.rgb(node))
        radiance.append(np.mean([r.radiance_on() for r in readings], axis=0))
        Ys = np.array([r.XYZ for r in readings])
        XYZ.append(Ys.mean(axis=0))
        spread.append(float(Ys[:, 1].std() / Ys[:, 1].mean()) if Ys[:, 1].mean() > 0 else 0.0)
        flagged += [f"{100 * params.rgb(node)} %: {r.status}" for r in readings if r.status != "ok"]
    first = state.current(params.patches()[0])[0]
    keywords = {
        "DESCRIPTOR": "colorstation spectral LUT measurement",
        "INSTRUMENT": model_info(params.instrument).label,
        "INSTRUMENT_MODEL": params.instrument,
        "INSTRUMENT_IDENTITY": first.identity or "unknown",
        "PROJECTOR": params.projector,
        "REPEATS": str(params.repeat),
        "REPEAT_MAX_SPREAD_Y": f"{max(spread):.6g}",
        "SIMULATED": "YES" if params.simulate else "NO",
    }
    if params.measurement_pixel is not None:
        keywords["MEASUREMENT_PIXEL"] = " ".join(f"{x:g}" for x in params.measurement_pixel)
    if params.scene:
        keywords["SCENE"] = params.scene
    checks = drift_checks(state)
    if checks:
        keywords["DRIFT_MAX_DY_PERCENT"] = f"{max(abs(c.delta_Y_percent) for c in checks):.4g}"
        keywords["DRIFT_MAX_DXY"] = f"{max(c.delta_xy for c in checks):.4g}"
    warnings = [f"{len(flagged)} readings flagged by the instrument: " + "; ".join(flagged[:5])] if flagged else []
    return np.array(rgb), np.array(radiance), np.array(XYZ), keywords, warnings
