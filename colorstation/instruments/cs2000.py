"""Konica Minolta CS-2000 / CS-2000A driver (protocol: instruments.md §2).

Commands end in CR LF; replies are ``OK00[,data…]`` or ``ERnn`` lines. The
link uses RTS/CTS flow control, as the protocol document specifies.
Connecting is ``RMTS,1`` (remote mode), ``IDDR`` (identity) and ``MSWE,0``:
with the MEASURE key enabled, reading the spectral blocks clears the data
and ``MEDR,2`` then answers ``ER20``. A reading is ``MEAS,1`` (first reply
``OK00,<estimated s>`` after the pre-measurement, which may take 10 s or
more; second reply ``OK00`` when done), the colorimetric data
``MEDR,2,0,00`` (X, Y, Z are fields 3–5), the measurement conditions
``MEDR,0,0,1`` (field 3: integration time in µs), then the spectrum in four
``MEDR,1,0,k`` blocks of 100/100/100/101 ASCII values (380–780 nm at 1 nm).
A calculation error is sent as ``-9.9999E+09`` (firmware 1.01: ``0``) in
place of a value; it is refused, never taken as radiance or XYZ.
"""

from __future__ import annotations

import numpy as np

from colorstation.errors import InstrumentProtocolError, InstrumentReportedError, InstrumentTimeout
from colorstation.instruments import parsers
from colorstation.instruments.base import Reading
from colorstation.instruments.serial_instrument import SerialInstrument
from colorstation.instruments.serial_link import PortSettings, SerialTransport, exchange_limit

EOL = b"\r\n"
REMOTE_ON, REMOTE_OFF, IDENTITY, MEASURE = "RMTS,1", "RMTS,0", "IDDR", "MEAS,1"
KEY_OFF = "MSWE,0"  # the MEASURE key off while in remote mode
SPECTRUM_BLOCKS = tuple(f"MEDR,1,0,{k}" for k in (1, 2, 3, 4))
COLORIMETRIC, CONDITIONS = "MEDR,2,0,00", "MEDR,0,0,1"

COMMAND_TIMEOUT_S = 15.0  # "the PC timeout should be at least 10 s" (manual, via LJacki/CS2000), with margin
OPTIONAL_TIMEOUT_S = 3.0  # identity, colorimetric data, conditions: fallbacks exist
MARGIN_S = 10.0  # added to the instrument's own estimate of the measuring time
CONNECT_LIMIT_S = 2 * COMMAND_TIMEOUT_S + OPTIONAL_TIMEOUT_S
READING_LIMIT_S = 300.0  # the longest manual integration is 120 s; 7 exchanges besides


class CS2000(SerialInstrument):
    """CS-2000 and CS-2000A (the identity reply tells them apart).

    Parameters
    ----------
    port : str
    timeout_s : float, optional
        Margin added to the instrument's estimated measuring time, and the
        cap of the command timeouts (default 10 s).
    baudrate : int
        115200 by default (specio, LJacki/CS2000); the RS-232C rate is
        selectable on the instrument; USB ignores it.
    rtscts : bool
        RTS/CTS hardware flow control (the protocol document and specio: on).

    ``timeout_s`` also bounds each whole exchange (connecting; one reading).
    """

    model, label = "cs2000", "CS-2000"

    def __init__(self, port: str, *, timeout_s: float | None = None, baudrate: int = 115200, rtscts: bool = True):
        self.port = port
        self.timeout_s = timeout_s
        self.settings = PortSettings(baudrate=baudrate, rtscts=rtscts)
        self.identity = ""
        self.transport: SerialTransport | None = None
        self._warnings: list[str] = []
        self._silent: set[str] = set()  # optional queries that got no answer: not asked again

    def _command(self, command: str, timeout_s: float | None = None) -> parsers.KMReply:
        t = self._require()
        t.flush_input()
        t.write(command.encode("ascii") + EOL)
        return parsers.parse_km_reply(
            t.read_line(timeout_s or self._wait(COMMAND_TIMEOUT_S), what=f"the reply to {command}"), command
        )

    def connect(self) -> None:
        with self._connecting(self.settings, CONNECT_LIMIT_S, "connecting (RMTS, IDDR, MSWE)"):
            self._command(REMOTE_ON)
            try:
                fields = self._optional(IDENTITY).fields
                variant = {"1": "CS-2000", "2": "CS-2000A"}.get(fields[1] if len(fields) > 1 else "", "")
                self.identity = " ".join(filter(None, (variant or ",".join(fields[:1]), *fields[2:3])))
            except (InstrumentReportedError, InstrumentProtocolError, InstrumentTimeout) as exc:
                self._warnings.append(f"no identity ({exc.message})")
            try:
                self._command(KEY_OFF)
            except InstrumentReportedError as exc:
                self._warnings.append(f"the MEASURE key stays enabled ({exc.message})")

    def _leave_remote(self) -> None:
        self._command(REMOTE_OFF, timeout_s=self._wait(2.0))

    def measure(self) -> Reading:
        t = self._require()
        with t.bounded(exchange_limit(READING_LIMIT_S, self.timeout_s), "the reading (MEAS, MEDR)"):
            return self._measure(t)

    def _measure(self, t: SerialTransport) -> Reading:
        warnings = list(self._warnings)
        first = self._command(MEASURE)
        estimate = parsers.parse_km_floats(first, MEASURE)
        seconds = max(float(estimate[0]), 0.0) if estimate.size else 0.0  # OK00 alone: no estimate
        margin = MARGIN_S if self.timeout_s is None else self.timeout_s
        done = t.read_line(seconds + margin, what="the end of the measurement (second MEAS,1 reply)")
        parsers.parse_km_reply(done, MEASURE)
        raw = [first.code + "".join("," + f for f in first.fields), done]
        colorimetric = self._colorimetric(warnings, raw)
        integration_s = self._integration_time(warnings)
        blocks = []
        for command in SPECTRUM_BLOCKS:
            reply = self._command(command)
            raw.append(",".join((reply.code, *reply.fields)))
            blocks.append(parsers.parse_km_floats(reply, command))
        wavelength_nm, radiance = parsers.km_spectrum(blocks)
        if colorimetric is None:
            from colorstation.colorimetry import spectral_to_XYZ
            from colorstation.spectra import resample

            XYZ, source = spectral_to_XYZ(resample(wavelength_nm, radiance)), "spectrum"
        else:
            XYZ, source = colorimetric, "instrument"
        parsers.km_check_calculated(wavelength_nm, radiance, XYZ if colorimetric is not None else None)
        return Reading(
            self.model,
            wavelength_nm,
            radiance,
            XYZ,
            integration_time_s=integration_s,
            raw="\r\n".join(raw),
            XYZ_source=source,
            identity=self.identity,
            warnings=tuple(warnings),
        )

    def _optional(self, command: str) -> parsers.KMReply:
        """A query with a fallback: quick timeout, and no second try once it went unanswered."""
        if command in self._silent:
            raise InstrumentTimeout(f"{command} went unanswered before")
        try:
            return self._command(command, min(self._wait(OPTIONAL_TIMEOUT_S), self._require().remaining()))
        except InstrumentTimeout:
            self._silent.add(command)
            raise

    def _colorimetric(self, warnings: list[str], raw: list[str]) -> np.ndarray | None:
        """XYZ from ``MEDR,2,0,00``; None (XYZ then comes from the spectrum) when it cannot be had."""
        try:
            reply = self._optional(COLORIMETRIC)
            raw.append(",".join((reply.code, *reply.fields)))
            return parsers.km_XYZ(reply)
        except (InstrumentReportedError, InstrumentProtocolError, InstrumentTimeout) as exc:
            warnings.append(f"no XYZ from {COLORIMETRIC} ({exc.message}); XYZ computed from the spectrum")
            return None

    def _integration_time(self, warnings: list[str]) -> float | None:
        try:
            reply = self._optional(CONDITIONS)
            if len(reply.fields) < 3:
                raise InstrumentProtocolError(f"{len(reply.fields)} fields", expected="3 or more")
            return float(parsers.parse_km_floats(parsers.KMReply(reply.code, reply.fields[2:3]), CONDITIONS)[0]) * 1e-6
        except (InstrumentReportedError, InstrumentProtocolError, InstrumentTimeout) as exc:
            warnings.append(f"no integration time from {CONDITIONS} ({exc.message})")
            return None
