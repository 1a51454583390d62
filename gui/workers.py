"""Long jobs off the UI thread: loading a scene, solving frames (latest wins).

:class:`SolveThread` keeps at most one pending job per key (a projector, or
a pair of projectors solved together): a job that arrives while an older one
with the same key is still waiting replaces it (counted in ``superseded``),
so when poses stream faster than frames are solved only the newest pose is
solved and the queue never grows. The application runs one thread per kind:
the preview overlay, the pair split at the preview scale, and the
full-resolution projector image; the last two at idle priority, so the slow
solves never delay the overlay. Results come back through Qt signals,
delivered on the UI thread.
"""

from __future__ import annotations

import sys
import threading
import traceback
import warnings

from PyQt6.QtCore import QThread, pyqtSignal

from colorstation.errors import ColorstationError, SceneWarning, SolveCancelled
from gui.model.jobs import PairJob, choose_pair, solve_job, solve_pair

WARM_UP_SCALE = 0.05  # a tiny solve per projector compiles the kernels before the first frame
IDLE_KINDS = ("split", "full")  # solved with the CPU the overlay and the UI leave


def engine_split_solver():
    """``colorstation.split.overlap.solve_overlapping``, looked up when first needed (as the
    scene loader looks up the Station), so the engine's split loads only for pairs."""
    from colorstation.split.overlap import solve_overlapping

    return solve_overlapping


class SolveThread(QThread):
    """A worker thread that solves the newest job per projector or pair.

    ``kind`` names the jobs it takes ("preview", "split", "full"); ``split_solver``
    solves a :class:`gui.model.jobs.PairJob` (default :func:`engine_split_solver`).
    Signals: ``solved(SolvedFrame)`` (one per projector of a pair job),
    ``failed(job, message)``.
    """

    solved = pyqtSignal(object)
    failed = pyqtSignal(object, str)

    def __init__(self, kind: str, parent=None, split_solver=None):
        super().__init__(parent)
        self.kind = kind
        self.split_solver = split_solver
        self.setObjectName(f"solve-{kind}")
        self._cond = threading.Condition()
        self._pending: dict = {}  # job key → job
        self._running_key = None  # key of the job being solved
        self._cancel_running = False  # a newer job of that key came, or the thread stops
        self._stopping = False
        self._cache: dict = {}
        self.submitted = self.superseded = self.completed = self.cancelled = 0

    def submit(self, job) -> None:
        """Queue ``job``, replacing a waiting job of the same key (thread-safe)."""
        with self._cond:
            self.submitted += 1
            if self._pending.pop(job.key, None) is not None:
                self.superseded += 1
            if isinstance(job, PairJob) and job.key == self._running_key:
                # a pair solve takes seconds: the one running is stale, start the newest sooner
                self._cancel_running = True
                self.cancelled += 1
            self._pending[job.key] = job  # re-inserted last: projectors take turns
            self._cond.notify()

    def discard(self, unwanted) -> None:
        """Drop the waiting jobs for which ``unwanted(job)`` is true (thread-safe)."""
        with self._cond:
            for key in [k for k, job in self._pending.items() if unwanted(job)]:
                del self._pending[key]

    def start(self, priority=None) -> None:
        """Start the thread; the split and full-resolution ones at idle priority (Linux: SCHED_IDLE),
        so they take only the CPU the overlay and the UI leave and never slow the overlay down."""
        if priority is None:
            priority = QThread.Priority.IdlePriority if self.kind in IDLE_KINDS else QThread.Priority.InheritPriority
        super().start(priority)

    def pending(self) -> int:
        with self._cond:
            return len(self._pending)

    def run(self) -> None:
        while True:
            with self._cond:
                while not self._pending and not self._stopping:
                    self._cond.wait()
                if self._stopping:
                    return
                job = self._pending.pop(next(iter(self._pending)))
                self._running_key, self._cancel_running = job.key, False
            try:
                if isinstance(job, PairJob):
                    results = solve_pair(
                        job,
                        self._cache,
                        self.split_solver or engine_split_solver(),
                        cancelled=lambda: self._cancel_running,
                    )
                else:
                    results = [solve_job(job, self._cache)]
            except SolveCancelled:
                continue  # superseded: its newer job is waiting
            except ColorstationError as exc:
                self.failed.emit(job, str(exc))
                continue
            except Exception as exc:  # a bug: say it in the UI, keep the traceback for the report
                traceback.print_exc(file=sys.stderr)
                self.failed.emit(job, f"{type(exc).__name__}: {exc}")
                continue
            finally:
                with self._cond:
                    self._running_key = None  # a job of that key arriving now has nothing to cancel
            with self._cond:
                self.completed += 1
            for result in results:
                self.solved.emit(result)

    def stop(self) -> None:
        """Drop waiting jobs, cancel a running pair solve (others finish), and join the thread."""
        with self._cond:
            self._stopping = True
            self._cancel_running = True
            self._pending.clear()
            self._cond.notify_all()
        self.wait()


def job_label(job) -> str:
    """Who a job is for, in messages: "a (preview)", "a + b (split)"."""
    who = " + ".join(job.names) if isinstance(job, PairJob) else job.projector
    return f"{who} ({job.kind})"


def connect_workers(model, workers: dict[str, SolveThread]) -> None:
    """Wire a :class:`gui.model.review.StationModel` to its solve threads (by kind): the model's
    ``request`` submits one job per kind, results and failures go back to the model; a
    change of the split setting drops the waiting jobs that no longer fit it."""

    def submit(name: str) -> None:
        for kind, worker in workers.items():
            job = model.job(name, kind)
            if job is not None:
                worker.submit(job)

    def drop_misfits(_on: bool) -> None:
        for worker in workers.values():
            worker.discard(lambda job: not model.expects(job))

    model.events.request.connect(submit)
    model.events.split.connect(drop_misfits)
    for worker in workers.values():
        worker.solved.connect(model.accept_frame)
        worker.failed.connect(lambda job, message: model.report_error(f"{job_label(job)}: {message}"))


class SceneLoader(QThread):
    """Loads a scene into a station and warms it up (BVH, LUTs, kernels) off the UI thread.

    Signals: ``loaded(station)``, ``failed(message)``. ``factory`` builds the station
    from the path (default :class:`colorstation.station.Station`); the warm-up solves
    ``variant`` (default: the first) with ``options``, the session's first settings,
    and, with ``split_solver`` given and two projectors or more, splits the first two
    (the split's first call costs about a second more than later ones).
    """

    loaded = pyqtSignal(object)
    failed = pyqtSignal(str)

    def __init__(self, path, options, variant: str | None = None, factory=None, split_solver=None, parent=None):
        super().__init__(parent)
        self.path = path
        self.variant = variant
        self.options = options
        self.factory = factory
        self.split_solver = split_solver
        self.warnings: list[str] = []  # the scene's SceneWarnings (unknown keys …), for the status bar
        self.setObjectName("scene-loader")

    def _load(self, factory):
        """``factory(path)``, keeping the scene's SceneWarnings in :attr:`warnings` (they are printed too)."""
        caught: list = []
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", SceneWarning)
                return factory(self.path)
        finally:  # also when the scene fails: a misspelt key may be why
            for warning in caught:  # catch_warnings is process-wide: show every warning as usual
                if issubclass(warning.category, SceneWarning):
                    self.warnings.append(str(warning.message))
                warnings.showwarning(warning.message, warning.category, warning.filename, warning.lineno)

    def run(self) -> None:
        try:
            if self.factory is None:
                from colorstation.station import Station

                factory = Station
            else:
                factory = self.factory
            station = self._load(factory)
            scene = station.scene
            if self.variant is not None and self.variant not in scene.variants:
                raise ColorstationError(
                    f"unknown variant {self.variant!r}",
                    file=scene.source,
                    key="variants",
                    expected=f"one of {', '.join(scene.variants)}",
                )
            variant = self.variant or next(iter(scene.variants), None)
            pair = choose_pair(scene.projectors)
            if variant is not None:
                for name in scene.projectors:
                    station.solve(name, variant, self.options, scale=WARM_UP_SCALE)
                if self.split_solver is not None and pair is not None:
                    self.split_solver(station, pair, variant, self.options, scale=WARM_UP_SCALE)
        except ColorstationError as exc:
            self.failed.emit(str(exc))
            return
        except Exception as exc:  # a bug: say it in the UI, keep the traceback for the report
            traceback.print_exc(file=sys.stderr)
            self.failed.emit(f"{type(exc).__name__}: {exc}")
            return
        self.loaded.emit(station)
