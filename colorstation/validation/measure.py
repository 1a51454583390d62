"""Measuring the validation points, journaled and resumable; the simulated measurement.

The whole compensated image is projected, as in a review. For each point
an :class:`Aimer` points the instrument at the surface point the pixel
lights (a real one asks the engineer; :class:`SimulatedProjection` hands
the simulator's radiance at that point to a simulated instrument), then the
instrument takes one reading. Each reading is appended to
``journal.jsonl`` through :class:`colorstation.measure.journal.Journal`
(one fsync'd line per reading), so a killed validation loses at most the
reading in flight and, run again, measures only the points still missing.

Journal records: ``header`` (``format`` ``colorstation-validation-journal``,
``version`` 1, ``created``, ``params``: scene, variant, projector,
instrument, simulate and every point's pixel and drive RGB — they must match
on resume), ``reading`` (``point`` number, ``pixel``, ``t``, ``reading`` as
:meth:`Reading.to_json`) and ``finished``. A point read twice (a
re-measure appended to the journal) counts with its latest reading, as in
every session journal (:meth:`Journal.resume`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from colorstation.instruments.base import Instrument, Reading
from colorstation.measure.journal import Journal
from colorstation.spectra import WAVELENGTHS
from colorstation.validation.plan import ValidationError, ValidationPoint

JOURNAL_NAME = "journal.jsonl"
FORMAT = "colorstation-validation-journal"
VERSION = 1


class Aimer(Protocol):
    """Points the instrument at a validation point before it is read."""

    def aim(self, point: ValidationPoint, done: int, total: int) -> None:
        """Return once the instrument sees ``point`` (``done`` of ``total`` measured so far)."""


def session_params(
    scene: str, variant: str, projector: str, instrument: str, simulate: bool, points: list[ValidationPoint]
) -> dict:
    """The journal header's parameters: what a resumed run must share (drive RGB to 1e-6)."""
    return {
        "scene": scene,
        "variant": variant,
        "projector": projector,
        "instrument": instrument,
        "simulate": simulate,
        "points": [{"pixel": list(p.pixel), "rgb": [round(x, 6) for x in p.rgb]} for p in points],
    }


@dataclass(frozen=True)
class SessionOutcome:
    """One reading per point number, and what this run did."""

    readings: dict[int, Reading]
    measured_now: int
    resumed_from: int
    dropped: str | None


def run_session(
    directory: str | Path,
    params: dict,
    points: list[ValidationPoint],
    instrument: Instrument,
    aimer: Aimer,
    progress: Callable[[ValidationPoint, Reading, int, int], None] | None = None,
) -> SessionOutcome:
    """Measure every point that the journal in ``directory`` does not hold yet.

    Parameters
    ----------
    directory : session directory (``journal.jsonl`` is created there)
    params : :func:`session_params` of this validation
    points : the plan, in measuring order
    instrument : not connected; connected only when something is left to measure
    aimer : aims the instrument at each point
    progress : called after each reading with (point, reading, done, total)
    """
    with Journal(Path(directory) / JOURNAL_NAME, FORMAT, error=ValidationError) as journal:
        readings = journal.resume(
            FORMAT,
            VERSION,
            params,
            "validation",
            same="the same scene, variant, projector, instrument and points",
            by="point",
            hint="; use a new --session",
            ignore=(),
        )
        pending = [p for p in points if p.index not in readings]
        resumed_from = len(points) - len(pending)
        if pending:
            with instrument:
                for k, point in enumerate(pending):
                    aimer.aim(point, resumed_from + k, len(points))
                    reading = instrument.measure()
                    journal.append_reading(reading, point=point.index, pixel=list(point.pixel))
                    readings[point.index] = reading
                    if progress is not None:
                        progress(point, reading, resumed_from + k + 1, len(points))
            journal.finish()
        return SessionOutcome(readings, len(pending), resumed_from, journal.dropped)


class SpectrumInstrument(Instrument):
    """An in-process spectroradiometer that reads whatever spectrum it was last given.

    Parameters
    ----------
    gain : float
        Calibration error: every reading is ``gain`` × the true radiance (1: exact).
    noise : float
        Relative noise per band and reading (:func:`colorstation.simulate.physics.instrument_noise`).
    seed : int, random seed of the noise
    """

    model = "simulated"
    label = "simulated spectroradiometer (colorstation.simulate)"

    def __init__(self, gain: float = 1.0, noise: float = 0.0, seed: int = 0):
        self.gain, self.noise = float(gain), float(noise)
        self._rng = np.random.default_rng(seed)
        self._spectrum: tuple[np.ndarray, np.ndarray] | None = None
        self.readings = 0

    def set_spectrum(self, wavelength_nm: np.ndarray, radiance: np.ndarray) -> None:
        """What the instrument sees next: radiance (n,) in W sr⁻¹ m⁻² nm⁻¹ on ``wavelength_nm`` (n,)."""
        self._spectrum = (np.asarray(wavelength_nm, dtype=np.float64), np.asarray(radiance, dtype=np.float64))

    def connect(self) -> None:
        return None

    def close(self) -> None:
        return None

    def measure(self) -> Reading:
        from colorstation.colorimetry import spectral_to_XYZ
        from colorstation.simulate.physics import instrument_noise

        if self._spectrum is None:
            raise ValidationError("the simulated instrument was read before it was aimed", key="instrument")
        wavelength, radiance = self._spectrum
        L = self.gain * radiance
        if self.noise > 0:
            L = instrument_noise(L[None], self.noise, self._rng)[0]
        self.readings += 1
        return Reading(self.model, wavelength, L, spectral_to_XYZ(L), XYZ_source="spectrum")


def lut_model(scene, projector: str | None):
    """The :class:`~colorstation.simulate.projector.ProjectorModel` that made ``projector``'s LUT,
    as its ``SIMULATED_PROJECTOR`` keyword names it (the demo's LUTs do); else, and for no or an
    unknown projector, :meth:`ProjectorModel.default` (``measure lut --simulate``'s)."""
    from colorstation.simulate.projector import SIMULATED_PROJECTOR_KEY, ProjectorModel, model_from_spec

    lut = scene.projectors[projector].lut if projector in scene.projectors else None
    spec = None if lut is None else lut.keywords.get(SIMULATED_PROJECTOR_KEY)
    return ProjectorModel.default() if spec is None else model_from_spec(spec, lut.source)


class SimulatedProjection:
    """An :class:`Aimer` for ``--simulate``: the simulated projector lights the point, plus the room.

    The radiance at the point is paper eq. 4 for the drive RGB of its pixel
    (:func:`colorstation.simulate.physics.radiance_on_surface`, distance in
    metres) plus the ambient (:func:`~colorstation.simulate.physics.ambient_radiance`)
    on the point's material; it goes to ``sink.set_spectrum`` (a
    :class:`SpectrumInstrument` or a pty instrument simulator).

    Parameters
    ----------
    scene : Scene
    model : ProjectorModel that made the projector's LUT (the truth)
    sink : object with ``set_spectrum(wavelength_nm, radiance)``
    """

    def __init__(self, scene, model, sink):
        self.scene, self.model, self.sink = scene, model, sink

    def radiance(self, point: ValidationPoint) -> np.ndarray:
        """(n_λ,) W sr⁻¹ m⁻² nm⁻¹ seen at ``point``."""
        from colorstation.simulate.physics import ambient_radiance, radiance_on_surface

        scene = self.scene
        m = scene.materials[point.material].reflectance
        d = point.distance * scene.units_scale
        L = radiance_on_surface(self.model, np.array([point.rgb]), d, point.cos_incidence, m)[0]
        a = scene.ambient
        return L + ambient_radiance(a.irradiance, a.up, a.floor_ratio, np.array([point.normal]), m)[0]

    def aim(self, point: ValidationPoint, done: int, total: int) -> None:
        self.sink.set_spectrum(WAVELENGTHS, self.radiance(point))
