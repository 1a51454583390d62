"""Long jobs off the UI thread: loading a scene, solving frames (latest wins).

:class:`SolveThread` keeps at most one pending job per key (a projector, or
a pair of projectors solved together): a job that arrives while an older one
with the same key is still waiting replaces it (counted in ``superseded``),
so when poses stream faster than frames are solved only the newest pose is
solved and the queue never grows. The application runs one thread per kind:
the preview overlay, the pair split at the preview scale, and the
full-resolution projector image, the last at idle priority, so it never delays
the overlay; the split at normal priority: while a pair projector moves its
split is the overlay on screen (the preview alone is not solved then), and at
idle priority any other process on the machine would stop it. Pair jobs are paced by a
:class:`gui.model.pacing.SplitPacer`: while a pose moves the split thread
solves at a reduced scale that keeps up and lets a split nearly done finish;
when the poses rest it solves them again at the full preview scale, and the
full-resolution thread starts the pair only then. Results come back through
Qt signals, delivered on the UI thread.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
import warnings

from PyQt6.QtCore import QThread, pyqtSignal

from colorstation.errors import ColorstationError, SceneWarning, SolveCancelled
from colorstation.invert.threads import kernel_threads
from gui.model.jobs import PairJob, choose_pair, solve_job, solve_pair
from gui.model.pacing import SplitPacer

WARM_UP_SCALE = 0.05  # a tiny solve per projector compiles the kernels before the first frame
IDLE_KINDS = ("full",)  # solved with the CPU the overlay and the UI leave
HOLD_POLL_S = 0.05  # a pair job held for another thread looks again this often
SINGLE_THREAD_SCALE = 0.3
"""Jobs at or below this scale (the preview, the split at the preview and moving scales) run their
kernels on one numba thread (this thread's only: numba's count is thread-local), so each solve
thread holds one core: in frames that small the parallel kernels spend more CPU waking and joining
OpenMP threads than they save — 4× for the preview, 12× for the split at the smallest moving
scale on two busy cores, as the pose search found (colorstation/plan/score.py; docs/performance.md, GUI)."""


def engine_split_solver():
    """``colorstation.split.overlap.solve_overlapping``, looked up when first needed (as the
    scene loader looks up the Station), so the engine's split loads only for pairs."""
    from colorstation.split.overlap import solve_overlapping

    return solve_overlapping


class SolveThread(QThread):
    """A worker thread that solves the newest job per projector or pair.

    ``kind`` names the jobs it takes ("preview", "split", "full"); ``split_solver``
    solves a :class:`gui.model.jobs.PairJob` (default :func:`engine_split_solver`);
    ``pacer`` paces pair jobs (default :meth:`SplitPacer.for_kind`); ``yield_to``, another
    SolveThread, holds this thread's pair jobs while that one has work for the pair
    (the full-resolution split waits for the preview-scale one at rest).
    Signals: ``solved(SolvedFrame)`` (one per projector of a pair job),
    ``failed(job, message)``. Counters: ``submitted``, ``superseded``, ``completed``,
    ``cancelled``, ``moving`` (pair jobs solved at a reduced scale), ``rested``
    (pair jobs solved again at the full preview scale when the poses rest).
    """

    solved = pyqtSignal(object)
    failed = pyqtSignal(object, str)

    def __init__(self, kind: str, parent=None, split_solver=None, pacer: SplitPacer | None = None):
        super().__init__(parent)
        self.kind = kind
        self.split_solver = split_solver
        self.pacer = pacer if pacer is not None else SplitPacer.for_kind(kind)
        self.yield_to: SolveThread | None = None
        self.setObjectName(f"solve-{kind}")
        self._cond = threading.Condition()
        self._pending: dict = {}  # job key → job
        self._arrived: dict = {}  # pair → clock time its newest job came
        self._moving: dict = {}  # pair → whether its newest job is moving (SplitPacer.note)
        self._rest: dict = {}  # pair → (job at the full preview scale, clock time it is due)
        self._running = None  # the job being solved, as solved
        self._running_since = 0.0
        self._cancel_running = False  # a newer job of that key cancels it, or the thread stops
        self._stopping = False
        self._cache: dict = {}
        self.submitted = self.superseded = self.completed = self.cancelled = self.moving = self.rested = 0

    def submit(self, job) -> None:
        """Queue ``job``, replacing a waiting job of the same key (thread-safe); a pair job may
        cancel the pair's split in progress (:meth:`SplitPacer.cancels`)."""
        with self._cond:
            self.submitted += 1
            if isinstance(job, PairJob) and not self._cancel_running and _same_work(self._running, job):
                self.superseded += 1  # both projectors of the pair asked: the split in progress answers it
                return
            if self._pending.pop(job.key, None) is not None:
                self.superseded += 1
            if isinstance(job, PairJob):
                now = time.monotonic()
                moving = self._moving[job.key] = self.pacer.note(job)
                self._arrived[job.key] = now
                self._rest.pop(job.key, None)
                running = self._running
                if (
                    running is not None
                    and running.key == job.key
                    and not self._cancel_running
                    and self.pacer.cancels(running, now - self._running_since, moving)
                ):
                    self._cancel_running = True  # the newer job's frame comes sooner than the running one's
                    self.cancelled += 1
            self._pending[job.key] = job  # re-inserted last: projectors take turns
            self._cond.notify()

    def discard(self, unwanted) -> None:
        """Drop the waiting jobs for which ``unwanted(job)`` is true (thread-safe)."""
        with self._cond:
            for key in [k for k, job in self._pending.items() if unwanted(job)]:
                del self._pending[key]
            for key in [k for k, (job, _due) in self._rest.items() if unwanted(job)]:
                del self._rest[key]

    def start(self, priority=None) -> None:
        """Start the thread; the full-resolution one at idle priority (Linux: SCHED_IDLE), so it
        takes only the CPU the overlay and the UI leave and never slows the overlay down."""
        if priority is None:
            priority = QThread.Priority.IdlePriority if self.kind in IDLE_KINDS else QThread.Priority.InheritPriority
        super().start(priority)

    def pending(self) -> int:
        with self._cond:
            return len(self._pending)

    def busy(self, key) -> bool:
        """Whether the thread has work for ``key``: waiting, running, or due when the poses rest."""
        with self._cond:
            running = self._running is not None and self._running.key == key
            return running or key in self._pending or key in self._rest

    def _next(self, now: float):
        """(the job to solve now, as solved; None) or (None, seconds to wait; None: until a submit)."""
        wait = None
        for key, job in self._pending.items():
            if not isinstance(job, PairJob):
                return self._pending.pop(key), None
            if self.pacer.wait_for_rest:
                left = self._arrived[key] + self.pacer.rest_s - now
                if left <= 0 and self.yield_to is not None and self.yield_to.busy(key):
                    left = HOLD_POLL_S
                if left > 0:
                    wait = left if wait is None else min(wait, left)
                    continue
                return self._pending.pop(key), None
            moving = self._moving.get(key, False) and now - self._arrived[key] < self.pacer.rest_s
            return self.pacer.solving(self._pending.pop(key), moving), None
        for key, (job, due) in self._rest.items():
            if now >= due:
                del self._rest[key]
                self.rested += 1
                return job, None
            wait = due - now if wait is None else min(wait, due - now)
        return None, wait

    def _solve(self, job) -> list:
        with kernel_threads(1 if job.scale <= SINGLE_THREAD_SCALE else None):
            if isinstance(job, PairJob):
                return solve_pair(
                    job, self._cache, self.split_solver or engine_split_solver(), cancelled=lambda: self._cancel_running
                )
            return [solve_job(job, self._cache)]

    def run(self) -> None:
        while True:
            with self._cond:
                job = None
                while not self._stopping:
                    job, wait = self._next(time.monotonic())
                    if job is not None:
                        break
                    self._cond.wait(wait)
                if self._stopping:
                    return
                self._running, self._running_since, self._cancel_running = job, time.monotonic(), False
            try:
                results = self._solve(job)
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
                    self._running = None  # a job of that key arriving now has nothing to cancel
            with self._cond:
                self.completed += 1
                if isinstance(job, PairJob):
                    self.pacer.record(job.scale, results[0].solve_ms / 1e3)
                    self.moving += job.moving
                    if job.moving and job.key not in self._pending:  # the newest poses, coarse: again when they rest
                        self._rest[job.key] = (self.pacer.at_rest(job), self._arrived[job.key] + self.pacer.rest_s)
                        self._cond.notify()
            for result in results:
                self.solved.emit(result)

    def stop(self) -> None:
        """Drop waiting jobs, cancel a running pair solve (others finish), and join the thread."""
        with self._cond:
            self._stopping = True
            self._cancel_running = True
            self._pending.clear()
            self._rest.clear()
            self._cond.notify_all()
        self.wait()


def _same_work(running, job: PairJob) -> bool:
    """Whether the pair job in progress (perhaps at a moving scale) solves what ``job`` asks."""
    return (
        isinstance(running, PairJob)
        and running.key == job.key
        and running.kind == job.kind
        and running.station is job.station
        and running.variant == job.variant
        and running.options == job.options
        and running.pose_stamps == job.pose_stamps
        and (running.reduced_from or running.scale) == job.scale
    )


def job_label(job) -> str:
    """Who a job is for, in messages: "a (preview)", "a + b (split)"."""
    who = " + ".join(job.names) if isinstance(job, PairJob) else job.projector
    return f"{who} ({job.kind})"


def connect_workers(model, workers: dict[str, SolveThread]) -> None:
    """Wire a :class:`gui.model.review.StationModel` to its solve threads (by kind): the model's
    ``request`` submits one job per kind, results and failures go back to the model; a
    change of the split setting drops the waiting jobs that no longer fit it. With both a
    "split" and a "full" thread, the full-resolution split waits for the preview-scale one."""

    def submit(name: str) -> None:
        for kind, worker in workers.items():
            job = model.job(name, kind)
            if job is not None:
                worker.submit(job)

    def drop_misfits(_on: bool) -> None:
        for worker in workers.values():
            worker.discard(lambda job: not model.expects(job))

    if "split" in workers and "full" in workers:
        workers["full"].yield_to = workers["split"]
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
