"""Journaled, resumable reading of the room light on the white tile (``measure ambient``).

Like :class:`colorstation.measure.uniformity_session.UniformitySession`, a session
is a directory whose ``journal.jsonl`` (:mod:`colorstation.measure.journal`)
holds a header with the parameters and one fsync'd record per reading; running
it again resumes where it stopped and refuses other parameters. The ``repeat``
readings are averaged (their spread reported); the result, ``ambient.csv``
(formats.md spectrum file: E_up in W m⁻² nm⁻¹), is written atomically.

Journal records: ``header`` (``format``, ``version``, ``params``), ``reading``
(``index``, ``t``, ``reading`` as :meth:`Reading.to_json`) and ``finished``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from colorstation.errors import MeasurementError
from colorstation.instruments.base import Instrument, Reading
from colorstation.measure.ambient import irradiance_from_tile
from colorstation.measure.journal import Journal
from colorstation.measure.session import JOURNAL_NAME, StoppableSession

RESULT_NAME = "ambient.csv"
FORMAT = "colorstation-ambient-journal"
VERSION = 1


@dataclass(frozen=True)
class AmbientParams:
    """What a session measures; all of it (but ``scene``) must match to resume.

    facing : the tile's unit normal (3,) in scene coordinates; weight : w(facing) of the
    scene's ambient model; tile : where the tile's reflectance came from.
    """

    instrument: str
    repeat: int
    facing: tuple[float, float, float]
    weight: float
    tile: str
    scene: str = ""
    simulate: bool = False

    def to_json(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


@dataclass(frozen=True)
class AmbientResult:
    """path : ambient.csv; irradiance : E_up (n_λ,) W m⁻² nm⁻¹; spread : max relative spread of Y between readings."""

    path: Path
    irradiance: np.ndarray
    readings: int
    measured_now: int
    resumed_from: int
    spread: float


class AmbientSession(StoppableSession):
    """Read (or resume reading) the white tile ``repeat`` times with the projectors black.

    ``reflectance`` (n_λ,) is the tile's; ``prepare()`` is called once before the first
    new reading (the CLI asks the operator to black the projectors and aim at the tile,
    the app blacks its outputs); ``progress(done, total)`` after each reading.
    """

    def __init__(
        self,
        directory: str | Path,
        params: AmbientParams,
        instrument: Instrument,
        reflectance: np.ndarray,
        *,
        prepare: Callable[[], None] | None = None,
        progress: Callable[[int, int], None] | None = None,
    ):
        if params.repeat < 1:
            raise MeasurementError(f"repeat {params.repeat}", key="--repeat", expected="at least 1 reading")
        self.directory = Path(directory)
        self.params = params
        self.instrument = instrument
        self.reflectance = np.asarray(reflectance, dtype=np.float64)
        self.prepare = prepare
        self.progress = progress
        super().__init__()

    def _readings(self, journal: Journal) -> dict[int, Reading]:
        same = "the same instrument, repeat, tile and facing"
        return journal.resume(FORMAT, VERSION, self.params.to_json(), "room light", same=same, by="index")

    def run(self) -> AmbientResult:
        """Take the readings not yet journaled, then write ambient.csv."""
        total = self.params.repeat
        with Journal(self.directory / JOURNAL_NAME, FORMAT) as journal:
            readings = self._readings(journal)
            pending = [i for i in range(total) if i not in readings]
            resumed_from = total - len(pending)
            if pending:
                if self.prepare is not None:
                    self.prepare()
                with self.instrument:
                    for k, index in enumerate(pending):
                        self._stop_point(journal, resumed_from + k, total, "readings taken")
                        reading = self.instrument.measure()
                        journal.append_reading(reading, index=index)
                        readings[index] = reading
                        if self.progress is not None:
                            self.progress(resumed_from + k + 1, total)
            L = np.array([readings[i].radiance_on() for i in range(total)])
            E_up = irradiance_from_tile(L.mean(axis=0), self.reflectance, self.params.weight, source=self.params.tile)
            path = self._write(E_up)
            journal.finish(RESULT_NAME)
        return AmbientResult(path, E_up, total, len(pending), resumed_from, _spread(readings))

    def _write(self, E_up: np.ndarray) -> Path:
        from colorstation.io.read import write_spectrum_csv
        from colorstation.spectra import WAVELENGTHS, Spectrum

        path = self.directory / RESULT_NAME
        partial = path.with_name(path.name + ".partial")
        write_spectrum_csv(partial, Spectrum(WAVELENGTHS, E_up, "irradiance", str(path)))
        os.replace(partial, path)
        return path


def _spread(readings: dict[int, Reading]) -> float:
    """(max − min) / mean of the readings' luminance Y; 0 for one reading or a black room."""
    Y = np.array([float(r.XYZ[1]) for r in readings.values()])
    return float((Y.max() - Y.min()) / Y.mean()) if Y.size > 1 and Y.mean() > 0 else 0.0
