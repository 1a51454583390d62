"""Simulated instruments on pseudo-terminals, with fault switches.

A simulator opens a pty pair, serves the master side from a thread and
speaks one instrument's byte protocol; the driver under test opens the
slave path (:attr:`PtySimulator.port`) with pyserial like a real device. It
records every byte it receives and the exact numbers it served, so tests
compare a reading with what was sent to the last digit.

Faults (:class:`Faults`), applied to measurement commands:
``timeout`` (no answer), ``garbage`` (bytes that are no reply), ``short``
(the reply stops half-way), ``error`` (the instrument's error code),
``disconnect`` (the port vanishes) and ``mute`` (no answer to anything,
from the start: a wrong port or a switched-off instrument).
"""

from __future__ import annotations

import errno
import os
import select
import threading
import tty
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from colorstation.errors import InstrumentError

FAULT_KINDS = ("timeout", "garbage", "short", "error", "disconnect", "mute")


@dataclass(frozen=True)
class Faults:
    """Which fault to play and when.

    Attributes
    ----------
    kind : str or None
        One of :data:`FAULT_KINDS`, or None for a healthy instrument.
    after : int
        Measurements served normally before the fault starts.
    times : int or None
        How many measurements are affected (None: every later one).
    """

    kind: str | None = None
    after: int = 0
    times: int | None = None

    def __post_init__(self):
        if self.kind is not None and self.kind not in FAULT_KINDS:
            raise InstrumentError(f"unknown simulator fault {self.kind!r}", expected=", ".join(FAULT_KINDS))

    def active(self, index: int) -> str | None:
        """The fault for the measurement number ``index`` (0-based), or None."""
        if self.kind is None or index < self.after:
            return None
        if self.times is not None and index >= self.after + self.times:
            return None
        return self.kind


def default_spectrum() -> tuple[np.ndarray, np.ndarray]:
    """A projector-like white: three Gaussian primaries, ~100 cd/m², on 380–780 nm at 5 nm."""
    w = np.arange(380.0, 781.0, 5.0)
    peaks = [(455.0, 12.0, 1.0), (545.0, 25.0, 0.8), (615.0, 18.0, 0.9)]
    v = sum(a * np.exp(-0.5 * ((w - c) / s) ** 2) for c, s, a in peaks)
    return w, 2.4e-3 * v / v.max() + 1.0e-6


class PtySimulator(ABC):
    """Base of the simulated serial instruments.

    Parameters
    ----------
    spectrum : (wavelength_nm (n,), radiance (n,)), optional
        What the instrument "sees" (W sr⁻¹ m⁻² nm⁻¹); resampled onto the
        instrument's native grid. Change it with :meth:`set_spectrum`.
    measure_seconds : float
        How long each measurement takes.
    faults : Faults, optional
    value_format : str
        ``str.format`` pattern of served spectral values; ``"{!r}"`` serves
        full-precision floats.
    """

    model = ""
    #: native grid (start, end, step) in nm
    grid_nm = (380.0, 780.0, 1.0)
    default_format = "{:.4e}"

    def __init__(
        self,
        spectrum=None,
        *,
        measure_seconds: float = 0.0,
        faults: Faults | None = None,
        value_format: str | None = None,
    ):
        self.measure_seconds = float(measure_seconds)
        self.faults = faults or Faults()
        self.value_format = value_format or self.default_format
        self.received = bytearray()
        self.commands: list[bytes] = []
        self.measurements = 0
        self.served: np.ndarray | None = None
        self.served_XYZ: np.ndarray | None = None
        self.port = ""
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master = self._slave = -1
        self.set_spectrum(*(spectrum if spectrum is not None else default_spectrum()))

    # -- what is measured -----------------------------------------------------------------
    def set_spectrum(self, wavelength_nm, radiance) -> None:
        """Set the light the instrument sees (any grid; thread-safe)."""
        with self._lock:
            self._spectrum = (np.asarray(wavelength_nm, float).copy(), np.asarray(radiance, float).copy())

    def native_grid(self) -> np.ndarray:
        start, end, step = self.grid_nm
        return np.arange(start, end + step / 2, step)

    def native_spectrum(self) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """(grid, values as served, their text) for the current spectrum."""
        import colour

        from colorstation.spectra import resample

        with self._lock:
            w, v = self._spectrum
        start, end, step = self.grid_nm
        values = resample(w, v, colour.SpectralShape(start, end, step), source="simulator")
        text = [self.value_format.format(float(x)) for x in values]
        self.served = np.array([float(t) for t in text])
        return self.native_grid(), self.served, text

    def XYZ_of_served(self) -> np.ndarray:
        """XYZ (cd/m²) of the last served spectrum (CIE 1931 2°, K_m = 683)."""
        from colorstation.colorimetry import spectral_to_XYZ
        from colorstation.spectra import resample

        return spectral_to_XYZ(resample(self.native_grid(), self.served))

    def next_fault(self) -> str | None:
        """Count a measurement and return the fault to play for it."""
        fault = self.faults.active(self.measurements)
        self.measurements += 1
        return fault

    # -- pty serving ----------------------------------------------------------------------
    def start(self) -> PtySimulator:
        import colorstation.colorimetry  # noqa: F401  (import colour-science now, not mid-reply)

        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        self._thread = threading.Thread(target=self._serve, name=f"sim-{self.model}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        for fd in (self._master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = -1

    def __enter__(self) -> PtySimulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _serve(self) -> None:
        while not self._stop.is_set() and self._master >= 0:
            try:
                ready, _, _ = select.select([self._master], [], [], 0.05)
                if not ready:
                    continue
                data = os.read(self._master, 4096)
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EIO, errno.EINTR):
                    continue
                return
            for i in range(len(data)):
                if self._master < 0 or self._stop.is_set():
                    return
                self.received += data[i : i + 1]
                self.feed(data[i : i + 1])

    def send(self, data: bytes) -> None:
        """Write ``data`` to the driver (gives up when stopped or disconnected)."""
        view = memoryview(data)
        while view and self._master >= 0 and not self._stop.is_set():
            try:
                _, ready, _ = select.select([], [self._master], [], 0.05)
                if ready:
                    view = view[os.write(self._master, view) :]
            except OSError:
                return

    def wait(self, seconds: float) -> bool:
        """Sleep like a busy instrument; False if the simulator is being stopped."""
        return not self._stop.wait(seconds)

    def disconnect(self) -> None:
        """Pull the cable: close the master side, so the driver's port fails."""
        fd, self._master = self._master, -1
        if fd >= 0:
            os.close(fd)

    @abstractmethod
    def feed(self, byte: bytes) -> None:
        """Handle one received byte (the protocol state machine)."""


def make_simulator(model: str, spectrum=None, **options):
    """The simulator class for a registry model name, instantiated (not started)."""
    from colorstation.instruments.sim import protocols as sim_devices
    from colorstation.instruments.sim.spotread import SimSpotread

    classes = {
        "pr655": sim_devices.SimPR655,
        "pr670": sim_devices.SimPR670,
        "cs2000": sim_devices.SimCS2000,
        "specbos": sim_devices.SimSpecbos,
        "spotread": SimSpotread,
    }
    if model not in classes:
        raise InstrumentError(f"no simulator for {model!r}", expected="one of " + ", ".join(classes))
    return classes[model](spectrum, **options)
