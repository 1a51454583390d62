"""Typed readings, the instrument interface and errors.

Every driver returns a :class:`Reading`: the spectrum exactly as the
instrument sent it (its own wavelength grid, values parsed digit for digit),
absolute XYZ, a status and the raw reply. Drivers are found by model name
through :data:`MODELS` (``instruments/models.py``, re-exported here);
importing this module opens no port and imports no driver (each is imported
when it is first asked for).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from colorstation.errors import (
    InstrumentDisconnected,
    InstrumentProtocolError,
    InstrumentReportedError,
    InstrumentTimeout,
)
from colorstation.instruments.models import MODELS, ModelInfo, model_info, open_instrument


def _frozen(values) -> np.ndarray:
    array = np.array(values, dtype=np.float64)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class Reading:
    """One measurement of one spot.

    Attributes
    ----------
    model : str
        Registry name of the instrument (``"pr670"``, ``"cs2000"``…).
    wavelength_nm : (n,) float64
        The instrument's own wavelength grid, strictly increasing.
    radiance : (n,) float64
        Spectral radiance in W sr⁻¹ m⁻² nm⁻¹, each value exactly the number
        the instrument printed (no rounding, no rescaling unless the unit had
        to be converted, which is done in decimal so the digits survive).
    XYZ : (3,) float64
        Absolute tristimulus values in cd/m² (Y is luminance).
    status : str
        ``"ok"``, or a short phrase for a usable but flagged reading
        (``"too dark (PR code -8)"``, ``"low light (PR code 18)"``).
    integration_time_s : float or None
        Integration time the instrument reports, in seconds; None where the
        protocol does not report it.
    raw : str
        The reply bytes of the measurement, decoded as Latin-1.
    XYZ_source : str
        ``"instrument"`` when the instrument sent XYZ, ``"spectrum"`` when it
        did not and XYZ was computed from the spectrum (CIE 1931 2°, K_m = 683).
    identity : str
        What the instrument said about itself (name, serial), or ``""``.
    warnings : tuple of str
        Things a user should know (a fallback taken, a unit converted).
    """

    model: str
    wavelength_nm: np.ndarray
    radiance: np.ndarray
    XYZ: np.ndarray
    status: str = "ok"
    integration_time_s: float | None = None
    raw: str = field(default="", repr=False)
    XYZ_source: str = "instrument"
    identity: str = ""
    warnings: tuple[str, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "wavelength_nm", _frozen(self.wavelength_nm))
        object.__setattr__(self, "radiance", _frozen(self.radiance))
        object.__setattr__(self, "XYZ", _frozen(self.XYZ))
        w, v = self.wavelength_nm, self.radiance
        if w.ndim != 1 or v.shape != w.shape or w.size < 2:
            raise InstrumentProtocolError(
                f"{self.model}: spectrum has {w.size} wavelengths and {v.size} values",
                expected="one value per wavelength, at least 2",
            )
        if np.any(np.diff(w) <= 0):
            raise InstrumentProtocolError(
                f"{self.model}: wavelengths are not increasing", expected="a strictly increasing grid"
            )
        if self.XYZ.shape != (3,):
            raise InstrumentProtocolError(f"{self.model}: XYZ has shape {self.XYZ.shape}", expected="3 values")
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(v)) and np.all(np.isfinite(self.XYZ))):
            raise InstrumentProtocolError(f"{self.model}: reading holds a non-finite number", expected="finite numbers")

    def radiance_on(self, shape=None) -> np.ndarray:
        """Radiance resampled onto ``shape`` (default the working shape), (n_λ,)."""
        from colorstation.spectra import WORKING_SHAPE, resample

        return resample(self.wavelength_nm, self.radiance, shape or WORKING_SHAPE, source=f"{self.model} reading")

    def to_json(self) -> dict:
        """A JSON-ready dict; floats stay Python floats so ``json`` writes them repr-exact."""
        return {
            "model": self.model,
            "status": self.status,
            "wavelength_nm": [float(x) for x in self.wavelength_nm],
            "radiance": [float(x) for x in self.radiance],
            "radiance_units": "W/(sr m^2 nm)",
            "XYZ": [float(x) for x in self.XYZ],
            "XYZ_units": "cd/m^2",
            "XYZ_source": self.XYZ_source,
            "integration_time_s": self.integration_time_s,
            "identity": self.identity,
            "warnings": list(self.warnings),
        }

    @classmethod
    def from_json(cls, data: dict) -> Reading:
        """Inverse of :meth:`to_json` (``raw`` is not stored there and comes back empty)."""
        try:
            return cls(
                model=data["model"],
                wavelength_nm=data["wavelength_nm"],
                radiance=data["radiance"],
                XYZ=data["XYZ"],
                status=data["status"],
                integration_time_s=data.get("integration_time_s"),
                XYZ_source=data.get("XYZ_source", "instrument"),
                identity=data.get("identity", ""),
                warnings=tuple(data.get("warnings", ())),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InstrumentProtocolError(
                f"stored reading is incomplete: {exc}", expected="a reading written by Reading.to_json"
            ) from None


class Instrument(ABC):
    """A connected spectroradiometer.

    Use as a context manager, or call :meth:`connect` and :meth:`close`
    yourself; nothing happens in ``__del__``.
    """

    #: registry name, set by each driver class
    model: str = ""
    #: human-readable model name, e.g. "Photo Research PR-670"
    label: str = ""

    @abstractmethod
    def connect(self) -> None:
        """Open the port and put the instrument into remote mode."""

    @abstractmethod
    def measure(self) -> Reading:
        """Take one reading of whatever the instrument points at."""

    @abstractmethod
    def close(self) -> None:
        """Leave remote mode (best effort) and release the port."""

    def __enter__(self) -> Instrument:
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = [
    "Instrument",
    "InstrumentDisconnected",
    "InstrumentProtocolError",
    "InstrumentReportedError",
    "InstrumentTimeout",
    "MODELS",
    "ModelInfo",
    "Reading",
    "model_info",
    "open_instrument",
]
