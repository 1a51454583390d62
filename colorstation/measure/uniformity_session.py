"""Journaled, resumable uniformity measurement: a spot at each lattice pixel on a wall.

Like :class:`colorstation.measure.session.MeasurementSession`, a session is a
directory whose ``journal.jsonl`` (:mod:`colorstation.measure.journal`: one
fsync'd line per reading, a torn last line repaired on opening) holds a
header with the parameters and one record per spot; running it again
resumes where it stopped and refuses other parameters. When every spot is
read it writes ``uniformity.ti3`` (formats.md, "Uniformity measurement")
atomically.

Journal records: ``header`` (``format``, ``version``, ``params``),
``reading`` (``spot`` index, ``pixel``, ``rgb``, ``t``, ``reading`` as
:meth:`Reading.to_json`) and ``finished`` (``file``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from colorstation.instruments.base import Instrument, Reading, model_info
from colorstation.measure.journal import Journal
from colorstation.measure.session import JOURNAL_NAME, StoppableSession
from colorstation.measure.uniformity_plan import Spot, spots

RESULT_NAME = "uniformity.ti3"
FORMAT = "colorstation-uniformity-journal"
VERSION = 1


class SpotDisplay(Protocol):
    """Shows one spot on the projector (the GUI's output window implements it)."""

    def show_spot(self, pixel: tuple[float, float], rgb: np.ndarray) -> None:
        """Light a small spot at projector pixel (u, v) with drive ``rgb`` (3,) 0…1, black around it."""


@dataclass(frozen=True)
class UniformityParams:
    """What a session measures; all of it must match to resume.

    pixels : ((u, v), …) the lattice and p; distance, cos_incidence : per pixel, from the wall.
    wall : the default wall's distance (scene units), or with a registered wall the distance of p's spot.
    wall_pose, projector_pose : a registered wall's pose and the projector's (pose-file dicts), else None.
    """

    projector: str
    instrument: str
    lattice: tuple[int, int]
    pixels: tuple[tuple[float, float], ...]
    distance: tuple[float, ...]
    cos_incidence: tuple[float, ...]
    wall: float
    measurement_pixel: tuple[float, float] | None = None
    scene: str = ""
    simulate: bool = False
    wall_pose: dict | None = None
    projector_pose: dict | None = None

    def to_json(self) -> dict:
        def lists(v):
            return [lists(x) for x in v] if isinstance(v, tuple | list) else v

        return {k: lists(v) for k, v in asdict(self).items()}

    @classmethod
    def from_json(cls, data: dict) -> UniformityParams:
        def tuples(v):
            return tuple(tuples(x) for x in v) if isinstance(v, list) else v

        return cls(**{k: tuples(v) for k, v in data.items()})

    def spots(self) -> list[Spot]:
        return spots(np.asarray(self.pixels, dtype=np.float64))


@dataclass(frozen=True)
class UniformityProgress:
    """After each spot: spots done of total, and the spot."""

    done: int
    total: int
    spot: Spot


@dataclass(frozen=True)
class UniformityResult:
    path: Path
    spots: int
    measured_now: int
    resumed_from: int


class UniformitySession(StoppableSession):
    """Measure (or resume measuring) the uniformity spots into a session directory.

    ``aim(spot)`` is called before the first drive of each pixel (the CLI
    prompts the operator to aim the instrument there); ``progress`` after each spot.
    """

    def __init__(
        self,
        directory: str | Path,
        params: UniformityParams,
        instrument: Instrument,
        display: SpotDisplay,
        *,
        aim: Callable[[Spot], None] | None = None,
        progress: Callable[[UniformityProgress], None] | None = None,
    ):
        self.directory = Path(directory)
        self.params = params
        self.instrument = instrument
        self.display = display
        self.aim = aim
        self.progress = progress
        super().__init__()

    def _readings(self, journal: Journal) -> dict[int, Reading]:
        return journal.resume(
            FORMAT,
            VERSION,
            self.params.to_json(),
            "uniformity",
            same="the same projector, instrument, lattice and wall",
            by="spot",
            hint=" (a LUT session is not a uniformity session)",
        )

    def run(self) -> UniformityResult:
        """Measure the spots not yet journaled, then write uniformity.ti3."""
        plan = self.params.spots()
        with Journal(self.directory / JOURNAL_NAME, FORMAT) as journal:
            readings = self._readings(journal)
            pending = [s for s in plan if s.index not in readings]
            resumed_from = len(plan) - len(pending)
            if pending:
                with self.instrument:
                    aimed = None
                    for k, spot in enumerate(pending):
                        self._stop_point(journal, resumed_from + k, len(plan), "spots measured")
                        if spot.pixel != aimed and self.aim is not None:
                            self.display.show_spot(spot.pixel, np.ones(3))
                            self.aim(spot)
                        aimed = spot.pixel
                        self.display.show_spot(spot.pixel, np.asarray(spot.rgb))
                        reading = self.instrument.measure()
                        journal.append_reading(reading, spot=spot.index, pixel=list(spot.pixel), rgb=list(spot.rgb))
                        readings[spot.index] = reading
                        if self.progress is not None:
                            self.progress(UniformityProgress(resumed_from + k + 1, len(plan), spot))
            path = self._write(plan, readings)
            journal.finish(RESULT_NAME)
        return UniformityResult(path, len(plan), len(pending), resumed_from)

    def _write(self, plan: list[Spot], readings: dict[int, Reading]) -> Path:
        from colorstation.io.uniformity import write_uniformity

        p = self.params
        where = {tuple(px): i for i, px in enumerate(p.pixels)}
        rows = [where[s.pixel] for s in plan]
        first = readings[plan[0].index]
        keywords = {
            "INSTRUMENT": model_info(p.instrument).label,
            "INSTRUMENT_IDENTITY": first.identity or "unknown",
            "PROJECTOR": p.projector,
            "LATTICE": f"{p.lattice[0]}x{p.lattice[1]}",
            "SIMULATED": "YES" if p.simulate else "NO",
        }
        if p.wall_pose is None:
            keywords["WALL_DISTANCE"] = f"{p.wall:g}"
        else:
            for key, pose in (("WALL_POSE", p.wall_pose), ("PROJECTOR_POSE", p.projector_pose)):
                numbers = [*np.ravel(pose["rotation"]), *pose["position"]]
                keywords[key] = " ".join(f"{x:.9g}" for x in numbers)
        if p.measurement_pixel is not None:
            keywords["MEASUREMENT_PIXEL"] = " ".join(f"{x:g}" for x in p.measurement_pixel)
        if p.scene:
            keywords["SCENE"] = p.scene
        path = self.directory / RESULT_NAME
        write_uniformity(
            path,
            [s.pixel for s in plan],
            np.asarray(p.distance)[rows],
            np.asarray(p.cos_incidence)[rows],
            [s.rgb for s in plan],
            np.array([readings[s.index].radiance_on() for s in plan]),
            keywords,
        )
        return path
