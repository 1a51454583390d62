"""JETI specbos 1211 (and 1201) driver, after ArgyllCMS ``spectro/specbos.c`` (instruments.md §3).

Commands are ASCII ending in one CR. Setters (``*conf``/``*para``/``*contr``)
answer ACK or NAK; queries answer a CR-terminated line; ``*init`` answers ACK
when accepted and BELL when the measurement is done; after a NAK,
``*stat:err?`` gives ``Error Code: N``. ENQ bytes may appear and are dropped.
The port speed is found by trying ``*idn?`` at 921600, 115200 and 38400 baud.
The identity tells the models apart (``JETI_SB1211…``; a 1201 answers
``SB05…``): the 1201 gets Argyll's longer limits (``*conf:maxtin 8000``, about
30 s per measurement). The range ends at the predefined end wavelength, at
most 830 nm, as Argyll does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colorstation.errors import InstrumentError, InstrumentProtocolError, InstrumentReportedError, InstrumentTimeout
from colorstation.instruments.base import Reading
from colorstation.instruments.parsers import (
    ACK,
    BELL,
    ENQ,
    NAK,
    parse_specbos_error,
    parse_specbos_sprad,
    parse_specbos_wave,
    parse_specbos_xyz,
    parse_specbos_Yxy,
    specbos_error_text,
)
from colorstation.instruments.serial_instrument import SerialInstrument
from colorstation.instruments.serial_link import PortSettings, SerialTransport, exchange_limit

CR = b"\r"
BAUDRATES = (921600, 115200, 38400)
IDN_TIMEOUT_S = 1.5
COMMAND_TIMEOUT_S = 2.0
FETCH_TIMEOUT_S = 6.0
CONNECT_LIMIT_S = 60.0  # the speed search and a dozen settings
MAX_END_NM = 830.0  # Argyll stops the range here (the calibration of the 1211 ends there)


@dataclass(frozen=True)
class SpecbosModel:
    """Per-model limits (Argyll specbos.c): the longest auto-exposure and the wait for BELL."""

    label: str
    max_integration_ms: int
    measure_timeout_s: float


SPECBOS_1211 = SpecbosModel("specbos 1211", 3000, 9.6 + 10.0)  # Argyll's 1211 budget + 10 s margin
SPECBOS_1201 = SpecbosModel("specbos 1201", 8000, 30.0)


def specbos_model(identity: str) -> SpecbosModel:
    """The model an ``*idn?`` answer names (a 1201 answers ``SB05…``); the 1211 when it says nothing."""
    return SPECBOS_1201 if identity.upper().startswith("SB05") or "1201" in identity else SPECBOS_1211


STALL_S = 0.5
FETCH_TRIES = 5  # the FT232R buffer can overrun; Argyll retries the fetch
EXCEEDED_CALIBRATED_RANGE = 141


class Specbos(SerialInstrument):
    """specbos 1201/1211 in emissive (radiance) mode.

    Parameters
    ----------
    port : str
    timeout_s : float, optional
        Longest wait for a measurement (default: the model's, 19.6 s for the
        1211, 30 s for the 1201); caps the command timeouts and bounds each
        whole exchange (connecting; one reading).
    baudrate : int, optional
        Skip the speed search and use this rate.
    max_integration_ms : int, optional
        Longest integration time auto-exposure may choose (default: the
        model's, 3000 ms for the 1211, 8000 ms for the 1201).
    """

    model, label = "specbos", "specbos 1211"  # the label becomes the model the identity names

    def __init__(
        self,
        port: str,
        *,
        timeout_s: float | None = None,
        baudrate: int | None = None,
        max_integration_ms: int | None = None,
    ):
        self.port = port
        self.timeout_s = timeout_s
        self.baudrates = (baudrate,) if baudrate else BAUDRATES
        self.max_integration_ms = None if max_integration_ms is None else int(max_integration_ms)
        self.spec = SPECBOS_1211
        self.identity = ""
        self.transport: SerialTransport | None = None
        self.range_nm = (380.0, 780.0)
        self.range_known = False
        self._warnings: list[str] = []

    # -- exchanges ------------------------------------------------------------------------
    def _send(self, command: str) -> None:
        t = self._require()
        t.flush_input()
        t.write(command.encode("ascii") + CR)

    def _error_code(self) -> int:
        """Ask ``*stat:err?`` after a NAK; -1 if the answer cannot be read."""
        try:
            self._send("*stat:err?")
            line = self._require().read_until(CR, self._wait(COMMAND_TIMEOUT_S), what="the error code")
            return parse_specbos_error(line.decode("latin-1"))
        except (InstrumentTimeout, InstrumentProtocolError):
            return -1

    def _refused(self, command: str) -> InstrumentReportedError:
        code = self._error_code()
        text = specbos_error_text(code) if code >= 0 else "error code unreadable"
        return InstrumentReportedError(
            f"{self._require().name}: {command} refused (error {code}: {text})", code=str(code)
        )

    def _set(self, command: str) -> None:
        """A setter: ACK, or NAK raised as :class:`InstrumentReportedError`."""
        self._send(command)
        reply = self._require().read_until(
            ACK + NAK, self._wait(COMMAND_TIMEOUT_S), what=f"the ACK to {command} (is a specbos on {self.port}?)"
        )
        if reply.endswith(NAK):
            raise self._refused(command)

    def _query(self, command: str, *, count: int = 1, timeout_s: float | None = None) -> str:
        """A query: text up to ``count`` CRs (fewer if the instrument stops), NAK raised."""
        self._send(command)
        reply = self._require().read_until(
            CR + NAK,
            timeout_s or self._wait(COMMAND_TIMEOUT_S),
            count=count,
            stall_s=STALL_S,
            allow_partial=True,
            what=f"the answer to {command}",
        )
        reply = reply.replace(ENQ, b"")
        if NAK in reply:
            raise self._refused(command)
        return reply.decode("latin-1")

    # -- session --------------------------------------------------------------------------
    def connect(self) -> None:
        with self._connecting(PortSettings(baudrate=self.baudrates[0]), CONNECT_LIMIT_S, "connecting (*idn?, setup)"):
            self._find_baudrate()
            self.spec = specbos_model(self.identity)
            self.label = self.spec.label
            self._setup()

    def _find_baudrate(self) -> None:
        t = self._require()
        for baudrate in self.baudrates:
            t.set_baudrate(baudrate)
            self._send("*idn?")
            try:
                reply = t.read_until(CR + NAK, self._wait(IDN_TIMEOUT_S), what="the answer to *idn?")
            except InstrumentTimeout:
                continue
            text = reply.replace(ENQ, b"").decode("latin-1").strip()
            if reply.endswith(NAK) or (text and text.isprintable()):
                self.identity = text
                return
        # Nothing answered *idn?: go on at the first rate; a silent instrument then fails on
        # the first setting with a timeout, one that only lacks *idn? still works.
        t.set_baudrate(self.baudrates[0])
        rates = ", ".join(str(b) for b in self.baudrates)
        self._warnings.append(f"no answer to *idn? at {rates} baud; using {self.baudrates[0]}")

    def _setup(self) -> None:
        """Argyll's setup for the 1201/1211; a refused setting is a warning, silence an error."""
        for command in (
            "*conf:default",
            "*para:calibn 0",
            "*para:expo 1",
            f"*conf:maxtin {self.max_integration_ms or self.spec.max_integration_ms}",
            "*conf:func 6",
            "*conf:form 4",
        ):
            self._try(self._set, command)
        try:
            head = self._query("*contr:mhead?")
            if "1" in head.split(":")[-1]:
                raise InstrumentError(
                    f"{self._require().name}: the ambient diffuser is on the measuring head",
                    expected="the diffuser removed (radiance, not illuminance)",
                )
        except InstrumentReportedError as exc:
            self._warnings.append(f"*contr:mhead? refused ({exc.message})")
        start, end = 380.0, 780.0
        try:
            start = parse_specbos_wave(self._query("*para:wavbeg?"))
            # The predefined range, ending at 830 nm at most as in Argyll.
            end = min(parse_specbos_wave(self._query("*para:wavend?")), MAX_END_NM)
            self.range_known = True
        except (InstrumentReportedError, InstrumentProtocolError) as exc:
            self._warnings.append(
                f"wavelength range unknown ({exc.message}); the spectrum's values "
                f"are taken to span {start:g}–{end:g} nm evenly"
            )
        self._set_range(start, end)
        self._try(self._set, "*conf:aver 1")

    def _try(self, setter, command: str) -> None:
        try:
            setter(command)
        except InstrumentReportedError as exc:
            self._warnings.append(exc.message)

    def _set_range(self, start: float, end: float) -> None:
        self.range_nm = (float(round(start)), float(round(end)))
        self._try(self._set, f"*conf:wran {self.range_nm[0]:.0f} {self.range_nm[1]:.0f} 1")

    # -- measuring ------------------------------------------------------------------------
    def _trigger(self, narrowed: bool = False) -> str:
        """``*init`` until BELL; on error 141 narrow the range to 380–780 nm once (as Argyll does)."""
        self._send("*init")
        reply = self._require().read_until(
            BELL + NAK, self._wait(self.spec.measure_timeout_s), what="the end of the measurement (BELL)"
        )
        if not reply.endswith(NAK):
            return reply.decode("latin-1")
        error = self._refused("*init")
        if error.code != str(EXCEEDED_CALIBRATED_RANGE) or narrowed:
            raise error
        self._warnings.append("error 141: wavelength range narrowed to 380–780 nm")
        self._set_range(max(self.range_nm[0], 380.0), min(self.range_nm[1], 780.0))
        return self._trigger(narrowed=True)

    def measure(self) -> Reading:
        t = self._require()
        limit = self.spec.measure_timeout_s + (FETCH_TRIES + 3) * FETCH_TIMEOUT_S
        with t.bounded(exchange_limit(limit, self.timeout_s), "the reading (*init, *fetch)"):
            return self._measure()

    def _measure(self) -> Reading:
        warnings = list(self._warnings)
        raw = [self._trigger()]
        start, end = self.range_nm
        n_bands = int(end - start) + 1 if self.range_known else None
        # without a known range read until the instrument stops sending (a stall), not to a count
        count = 2 + n_bands + 1 if n_bands else 1 << 20
        for attempt in range(FETCH_TRIES):
            text = self._query("*fetch:sprad", count=count, timeout_s=self._wait(FETCH_TIMEOUT_S))
            try:
                radiance = parse_specbos_sprad(text, n_bands)
                break
            except InstrumentProtocolError as exc:
                if attempt == FETCH_TRIES - 1:
                    raise InstrumentProtocolError(
                        f"{self._require().name}: {exc.message} (after {FETCH_TRIES} tries)", expected=exc.expected
                    ) from None
        raw.append(text)
        wavelength_nm = np.arange(start, end + 0.5, 1.0) if n_bands else np.linspace(start, end, radiance.size)
        XYZ, source = self._XYZ(wavelength_nm, radiance, warnings, raw)
        return Reading(
            self.model,
            wavelength_nm,
            radiance,
            XYZ,
            raw="".join(raw),
            XYZ_source=source,
            identity=self.identity,
            warnings=tuple(warnings),
        )

    def _XYZ(self, wavelength_nm, radiance, warnings: list[str], raw: list[str]) -> tuple[np.ndarray, str]:
        try:
            text = self._query("*fetch:XYZ", count=3)
            raw.append(text)
            return parse_specbos_xyz(text), "instrument"
        except (InstrumentReportedError, InstrumentProtocolError, InstrumentTimeout):
            pass
        try:  # older firmware: luminance and chromaticity instead
            return parse_specbos_Yxy(self._query("*fetch:PHOTOmetric"), self._query("*fetch:CHROMXY")), "instrument"
        except (InstrumentReportedError, InstrumentProtocolError, InstrumentTimeout) as exc:
            warnings.append(f"no XYZ from the instrument ({exc.message}); XYZ computed from the spectrum")
        from colorstation.colorimetry import spectral_to_XYZ
        from colorstation.spectra import resample

        return spectral_to_XYZ(resample(wavelength_nm, radiance)), "spectrum"
