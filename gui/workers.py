"""Long jobs off the UI thread: loading a scene, solving frames (latest wins).

:class:`SolveThread` keeps at most one pending job per projector: a job that
arrives while an older one for the same projector is still waiting replaces
it (counted in ``superseded``), so when poses stream faster than frames are
solved only the newest pose is solved and the queue never grows. The
application runs one thread for the preview overlay and one for the
full-resolution projector image, so the slow full solve never delays the
overlay. Results come back through Qt signals, delivered on the UI thread.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback

from PyQt6.QtCore import QThread, pyqtSignal

from colorstation.errors import ColorstationError
from gui.models import SolvedFrame, SolveJob

WARM_UP_SCALE = 0.05  # a tiny solve per projector compiles the kernels before the first frame


def solve_job(job: SolveJob, cache: dict, clock=time.monotonic) -> SolvedFrame:
    """Solve one job on its station; ``cache`` keeps the last geometry per (projector, scale)
    so that a change of variant or options at an unchanged pose skips the ray cast."""
    t0 = time.perf_counter()
    key = (id(job.station), job.projector, job.scale)
    pose_key = (job.pose.rotation.tobytes(), job.pose.position.tobytes())
    cached = cache.get(key)
    if cached is not None and cached[0] == pose_key:
        geometry = cached[1]
    else:
        geometry = job.station.geometry(job.projector, job.pose, job.scale)
        cache[key] = (pose_key, geometry)
    frame = job.station.solve(job.projector, job.variant, job.options, geometry=geometry)
    stats = frame.stats()
    return SolvedFrame(job, frame, geometry, stats, clock(), (time.perf_counter() - t0) * 1e3)


class SolveThread(QThread):
    """A worker thread that solves the newest job per projector.

    Signals: ``solved(SolvedFrame)``, ``failed(SolveJob, message)``.
    """

    solved = pyqtSignal(object)
    failed = pyqtSignal(object, str)

    def __init__(self, kind: str, parent=None):
        super().__init__(parent)
        self.kind = kind
        self.setObjectName(f"solve-{kind}")
        self._cond = threading.Condition()
        self._pending: dict[str, SolveJob] = {}
        self._stopping = False
        self._cache: dict = {}
        self.submitted = self.superseded = self.completed = 0

    def submit(self, job: SolveJob) -> None:
        """Queue ``job``, replacing a waiting job of the same projector (thread-safe)."""
        with self._cond:
            self.submitted += 1
            if self._pending.pop(job.projector, None) is not None:
                self.superseded += 1
            self._pending[job.projector] = job  # re-inserted last: projectors take turns
            self._cond.notify()

    def start(self, priority=None) -> None:
        """Start the thread; the full-resolution one at idle priority (Linux: SCHED_IDLE), so
        it takes only the CPU the overlay and the UI leave and never slows the overlay down."""
        if priority is None:
            priority = QThread.Priority.IdlePriority if self.kind == "full" else QThread.Priority.InheritPriority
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
            try:
                result = solve_job(job, self._cache)
            except ColorstationError as exc:
                self.failed.emit(job, str(exc))
                continue
            except Exception as exc:  # a bug: say it in the UI, keep the traceback for the report
                traceback.print_exc(file=sys.stderr)
                self.failed.emit(job, f"{type(exc).__name__}: {exc}")
                continue
            with self._cond:
                self.completed += 1
            self.solved.emit(result)

    def stop(self) -> None:
        """Drop waiting jobs, let the running one finish, and join the thread."""
        with self._cond:
            self._stopping = True
            self._pending.clear()
            self._cond.notify_all()
        self.wait()


def connect_workers(model, workers: dict[str, SolveThread]) -> None:
    """Wire a :class:`gui.models.StationModel` to its solve threads (by kind): the model's
    ``request`` submits one job per kind, results and failures go back to the model."""

    def submit(name: str) -> None:
        for kind, worker in workers.items():
            job = model.job(name, kind)
            if job is not None:
                worker.submit(job)

    model.events.request.connect(submit)
    for worker in workers.values():
        worker.solved.connect(model.accept_frame)
        worker.failed.connect(lambda job, message: model.report_error(f"{job.projector} ({job.kind}): {message}"))


class SceneLoader(QThread):
    """Loads a scene into a station and warms it up (BVH, LUTs, kernels) off the UI thread.

    Signals: ``loaded(station)``, ``failed(message)``. ``factory`` builds the station
    from the path (default :class:`colorstation.station.Station`); the warm-up solves
    ``variant`` (default: the first) with ``options``, the session's first settings.
    """

    loaded = pyqtSignal(object)
    failed = pyqtSignal(str)

    def __init__(self, path, options, variant: str | None = None, factory=None, parent=None):
        super().__init__(parent)
        self.path = path
        self.variant = variant
        self.options = options
        self.factory = factory
        self.setObjectName("scene-loader")

    def run(self) -> None:
        try:
            if self.factory is None:
                from colorstation.station import Station
                factory = Station
            else:
                factory = self.factory
            station = factory(self.path)
            scene = station.scene
            if self.variant is not None and self.variant not in scene.variants:
                raise ColorstationError(f"unknown variant {self.variant!r}", file=scene.source, key="variants",
                                        expected=f"one of {', '.join(scene.variants)}")
            variant = self.variant or next(iter(scene.variants), None)
            for name in scene.projectors:
                if variant is not None:
                    station.solve(name, variant, self.options, scale=WARM_UP_SCALE)
        except ColorstationError as exc:
            self.failed.emit(str(exc))
            return
        except Exception as exc:  # a bug: say it in the UI, keep the traceback for the report
            traceback.print_exc(file=sys.stderr)
            self.failed.emit(f"{type(exc).__name__}: {exc}")
            return
        self.loaded.emit(station)
