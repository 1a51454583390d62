"""Work items of the solve threads and their answers (Qt-free).

A :class:`SolveJob` solves one projector alone (``colorstation.station.Station.solve``);
a :class:`PairJob` solves two overlapping projectors together
(``colorstation.split.overlap.solve_overlapping``, paper Sec. 6) and answers with one
:class:`SolvedFrame` per projector, each carrying a per-projector view of the
pair job (:meth:`PairJob.view`), so the model accepts both like any frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from colorstation.poses import Pose
from colorstation.solve.frame import SolveOptions


@dataclass(frozen=True)
class SolveJob:
    """One frame to solve: everything a worker needs, nothing it must ask the UI for.

    ``pose_stamp`` is when the pose arrived (receive time for tracking),
    ``submitted`` when the job was made; both on the model's clock. A frame
    solved as part of a pair has ``pair`` (leader, follower) and
    ``partner_stamp``, the pose stamp of the other projector it was solved with;
    ``reduced_from`` is the preview scale a split solved while moving was
    reduced from (``scale`` is the one it was solved at; None: not reduced).
    """

    station: Any = field(compare=False, repr=False)
    projector: str
    kind: str
    variant: str
    options: SolveOptions
    pose: Pose = field(compare=False)
    scale: float
    pose_stamp: float
    submitted: float
    pair: tuple[str, str] | None = None
    partner_stamp: float | None = None
    reduced_from: float | None = None

    @property
    def moving(self) -> bool:
        """Solved at a reduced scale while the pose moved (gui.model.pacing)."""
        return self.reduced_from is not None

    @property
    def key(self) -> str:
        """What a newer job replaces a waiting one by (latest wins): the projector."""
        return self.projector


@dataclass(frozen=True)
class PairJob:
    """Two projectors' frames solved together where they overlap.

    ``names`` is (leader, follower); ``poses`` and ``pose_stamps`` map each
    name to the pose it is solved at and when that pose arrived; ``kind`` is
    "split" (preview scale) or "full"; the rest, ``reduced_from`` included (set by the
    split thread while the pose moves), as in :class:`SolveJob`.
    """

    station: Any = field(compare=False, repr=False)
    names: tuple[str, str]
    kind: str
    variant: str
    options: SolveOptions
    poses: dict[str, Pose] = field(compare=False)
    scale: float
    pose_stamps: dict[str, float]
    submitted: float
    reduced_from: float | None = None

    @property
    def moving(self) -> bool:
        """Solved at a reduced scale while the pose moved (gui.model.pacing)."""
        return self.reduced_from is not None

    @property
    def key(self) -> tuple[str, str]:
        """What a newer job replaces a waiting one by (latest wins): the pair."""
        return self.names

    def view(self, name: str) -> SolveJob:
        """The job as seen from projector ``name`` (one of ``names``)."""
        partner = self.names[1] if name == self.names[0] else self.names[0]
        return SolveJob(
            self.station,
            name,
            self.kind,
            self.variant,
            self.options,
            self.poses[name],
            self.scale,
            self.pose_stamps[name],
            self.submitted,
            self.names,
            self.pose_stamps[partner],
            self.reduced_from,
        )


@dataclass(frozen=True)
class SolvedFrame:
    """A worker's answer: the engine's ``ProjectorFrame`` with its geometry and stats.

    ``frame`` is :class:`colorstation.solve.frame.ProjectorFrame` (a
    :class:`colorstation.split.overlap.SplitFrame` from a pair job); ``geometry`` the
    :class:`colorstation.solve.pixels.PixelGeometry` it was solved on; ``stats`` is
    ``frame.stats()`` (computed off the UI thread); ``solved`` the clock time
    the solve ended; ``solve_ms`` geometry + solve time (of the whole pair
    for a pair job); ``cpu_ms`` the CPU time the solving thread spent on it
    (its numba kernels included where it runs them on one thread; not the ray
    caster's own threads): a figure the machine's load does not change.
    """

    job: SolveJob
    frame: Any
    geometry: Any
    stats: dict
    solved: float
    solve_ms: float
    cpu_ms: float | None = None


def cached_geometry(station, name: str, pose: Pose, scale: float, cache: dict):
    """The geometry of projector ``name`` at ``pose`` and ``scale``; ``cache`` keeps the last
    one per (station, projector, scale), so a new variant or option at the same pose skips
    the ray cast."""
    key = (id(station), name, scale)
    pose_key = (pose.rotation.tobytes(), pose.position.tobytes())
    cached = cache.get(key)
    if cached is not None and cached[0] == pose_key:
        return cached[1]
    geometry = station.geometry(name, pose, scale)
    cache[key] = (pose_key, geometry)
    return geometry


def solve_job(job: SolveJob, cache: dict, clock=time.monotonic) -> SolvedFrame:
    """Solve one projector alone on its station; ``cache`` as in :func:`cached_geometry`.

    A preview keeps the last interreflection field as it is (a coarse estimate while the
    projector moves); the full-resolution solve converges it when the pose rests.
    """
    t0, c0 = time.perf_counter(), time.thread_time()
    geometry = cached_geometry(job.station, job.projector, job.pose, job.scale, cache)
    frame = job.station.solve(
        job.projector, job.variant, job.options, geometry=geometry, refine_stray=job.kind != "preview"
    )
    stats = frame.stats()
    cpu_ms = (time.thread_time() - c0) * 1e3
    return SolvedFrame(job, frame, geometry, stats, clock(), (time.perf_counter() - t0) * 1e3, cpu_ms)


def solve_pair(job: PairJob, cache: dict, split_solver, cancelled=None, clock=time.monotonic) -> list[SolvedFrame]:
    """Solve both projectors of ``job`` together; one :class:`SolvedFrame` per projector.

    ``split_solver`` has the signature of ``colorstation.split.overlap.solve_overlapping``
    (station, names, variant, options, poses, scale=…, geometries=…, cancelled=…, compare=…)
    → {name: SplitFrame}; ``cache`` as in :func:`cached_geometry`; ``cancelled``
    () → bool stops the solve between its stages (``SolveCancelled``).
    """
    t0, c0 = time.perf_counter(), time.thread_time()
    geometries = {name: cached_geometry(job.station, name, job.poses[name], job.scale, cache) for name in job.names}
    frames = split_solver(
        job.station,
        job.names,
        job.variant,
        job.options,
        dict(job.poses),
        scale=job.scale,
        geometries=geometries,
        cancelled=cancelled,
        compare=not job.moving,  # the other method's count only at rest: it doubles the split's repair
    )
    stats = {name: frames[name].stats() for name in job.names}
    solve_ms, cpu_ms, now = (time.perf_counter() - t0) * 1e3, (time.thread_time() - c0) * 1e3, clock()
    return [
        SolvedFrame(job.view(name), frames[name], geometries[name], stats[name], now, solve_ms, cpu_ms)
        for name in job.names
    ]


def choose_pair(names) -> tuple[str, str] | None:
    """The projectors the split applies to: the first two in scene order, leader first
    (None with fewer than two). As the CLI, more than two are solved one by one."""
    names = list(names)
    return (names[0], names[1]) if len(names) >= 2 else None


def pair_note(names) -> str | None:
    """What the split leaves out with more than two projectors (None otherwise)."""
    names = list(names)
    if len(names) <= 2:
        return None
    return (
        f"{len(names)} projectors: {names[0]} and {names[1]} are split where they overlap, "
        f"{', '.join(names[2:])} solved alone (the split is defined for two)"
    )
