"""Photo Research SpectraScan PR-655 / PR-670 driver (protocol: instruments.md §1.1–1.2).

Link: 9600 8N1, no handshake; every byte is written alone with a 50 ms gap
(the meters drop characters that come faster). ``PHOTO`` without CR enters
remote mode; every other command ends in CR (LF as psychopy sends it, with
``eol="lf"``); ``Q`` leaves remote mode. A reading is ``M5`` (measure,
return the spectrum: a header line then one ``wl,value`` line per
wavelength) followed by ``D2`` (XYZ of the same measurement, without
measuring again). The status codes differ per model
(:data:`~colorstation.instruments.parsers.PR655_STATUS`,
:data:`~colorstation.instruments.parsers.PR670_STATUS`): a sync failure is
measured again with sync off (``SS0``), too little light gives a zero
reading, an undocumented code is an error.
"""

from __future__ import annotations

import time

import numpy as np

from colorstation.errors import InstrumentError, InstrumentProtocolError, InstrumentReportedError, InstrumentTimeout
from colorstation.instruments.base import Reading
from colorstation.instruments.parsers import (
    PR655_STATUS,
    PR670_STATUS,
    PR_UNITS,
    PRSpectrum,
    PRStatusTable,
    parse_pr_spectrum,
    parse_pr_xyz,
)
from colorstation.instruments.serial_instrument import SerialInstrument
from colorstation.instruments.serial_link import PortSettings, SerialTransport, exchange_limit

EOLS = {"cr": b"\r", "lf": b"\n"}  # command terminators: the manual's CR, psychopy's LF
ENTER_REMOTE = b"PHOTO"  # no CR (PR655init.m)
LEAVE_REMOTE = b"Q"  # no CR, no reply
MEASURE_SPECTRUM, LAST_XYZ, SYNC_OFF = b"M5", b"D2", b"SS0"

PHOTO_TIMEOUT_S = 10.0  # PR670init.m
MEASURE_TIMEOUT_S = 300.0  # PR670measspd.m (a dark spectrum can take minutes)
COMMAND_TIMEOUT_S = 5.0
STALL_S = 2.0  # longest silence inside a reply once it has started
TAIL_S = 0.2  # wait for further lines after the last expected wavelength
FOOT_LAMBERT = 3.4262590996  # cd/m² per fL
CONNECT_LIMIT_S = 2 * PHOTO_TIMEOUT_S + 10.0  # two PHOTO tries and the settle pause
READING_LIMIT_S = 2 * MEASURE_TIMEOUT_S + 30.0  # a sync-off retry included


class PR6xx(SerialInstrument):
    """Common driver of the PR-6xx family; subclasses fix the native grid.

    Parameters
    ----------
    port : str
        Serial device or pyserial URL.
    timeout_s : float, optional
        Longest wait for a measurement (default 300 s); also caps the
        command timeouts (10 s for ``PHOTO``, 5 s otherwise).
    char_gap_s : float
        Pause after each byte written (default 0.05 s as in Psychtoolbox).
    baudrate : int
    settle_s : float
        Pause after ``Q`` when remote mode has to be re-entered (0.5 s).
    stall_s : float
        Longest silence inside a reply once it has started (2 s).
    eol : str
        Command terminator, ``"cr"`` (the manual, default) or ``"lf"`` (psychopy).

    ``timeout_s`` also bounds each whole exchange (connecting; one reading
    with its sync-off retry and D2), so no instrument behaviour can make a
    call last longer.
    """

    #: native grid (start, end, step) in nm, used for "too dark" zero readings
    grid_nm: tuple[float, float, float] = (380.0, 780.0, 2.0)
    #: what the model's status codes mean
    status_table: PRStatusTable = PR670_STATUS

    def __init__(
        self,
        port: str,
        *,
        timeout_s: float | None = None,
        char_gap_s: float = 0.05,
        baudrate: int = 9600,
        settle_s: float = 0.5,
        stall_s: float = STALL_S,
        eol: str = "cr",
    ):
        if eol not in EOLS:
            raise InstrumentError(f"unknown command terminator {eol!r}", expected=" or ".join(EOLS))
        self.eol = EOLS[eol]
        self.port = port
        self.timeout_s = timeout_s
        self.settings = PortSettings(baudrate=baudrate, char_gap_s=char_gap_s)
        self.settle_s = settle_s
        self.stall_s = stall_s
        self.identity = ""
        self.transport: SerialTransport | None = None
        self._d2_silent = False  # D2 went unanswered once: XYZ from the spectrum from then on

    def _command(self, command: bytes) -> None:
        self._require().write(command + self.eol)

    # -- session --------------------------------------------------------------------------
    def connect(self) -> None:
        with self._connecting(self.settings, CONNECT_LIMIT_S, "connecting (PHOTO)") as limit:
            # two tries, each with its quiet tail, fit in the limit
            self._enter_remote(min(PHOTO_TIMEOUT_S, max((limit - self.settle_s - 3 * TAIL_S) / 2, 0.1)))

    def _enter_remote(self, wait_s: float) -> None:
        """``PHOTO``, and once more after ``Q`` if unanswered; each try waits ``wait_s``."""
        t = self.transport
        t.flush_input()
        t.write(ENTER_REMOTE)
        try:
            reply = t.read_quiet(wait_s, TAIL_S, what="the answer to PHOTO")
        except InstrumentTimeout:
            # The meter answers PHOTO only when it is not in remote mode yet (PR670init.m):
            # end any half-sent command, leave remote mode, and ask again.
            t.write(self.eol + LEAVE_REMOTE)
            time.sleep(self.settle_s)
            t.drain()
            t.flush_input()
            t.write(ENTER_REMOTE)
            try:
                reply = t.read_quiet(wait_s, TAIL_S, what="the answer to PHOTO")
            except InstrumentTimeout:
                raise InstrumentTimeout(
                    f"{t.name}: no answer to PHOTO (remote mode) after two tries",
                    expected="the meter switched on, in its main menu, connected by USB",
                ) from None
        self.identity = reply.decode("latin-1").strip()

    def _leave_remote(self) -> None:
        self.transport.write(LEAVE_REMOTE)

    # -- measuring ------------------------------------------------------------------------
    def _read_spectrum(self, what: str) -> tuple[PRSpectrum, str]:
        """Read an ``M5`` reply line by line; stop once the grid has reached its end."""
        t = self._require()
        lines: list[str] = []
        header = None
        while header is None:
            try:
                line = t.read_line(
                    self._wait(MEASURE_TIMEOUT_S) if not lines else self.stall_s, what=what, stall_s=self.stall_s
                )
            except InstrumentTimeout:
                if lines:
                    raise InstrumentProtocolError(
                        f"{t.name}: unexpected reply to {what}: {lines!r}"[:300],
                        expected="qqqqq,U,peak,radiometric,photon",
                    ) from None
                raise
            lines.append(line)
            if line.count(",") == 4:
                header = line
            elif "," not in line and line.lstrip("+-").isdigit():
                return parse_pr_spectrum(line), line
            elif len(lines) > 3:
                raise InstrumentProtocolError(
                    f"{t.name}: unexpected reply to {what}: {lines!r}"[:300], expected="qqqqq,U,peak,radiometric,photon"
                )
        end_nm, reached = self.grid_nm[1], False
        while True:
            try:
                line = t.read_line(
                    TAIL_S if reached else self.stall_s, what=f"the spectrum lines of {what}", stall_s=self.stall_s
                )
            except InstrumentTimeout:
                if reached:
                    break
                got = len(lines) - 1
                raise InstrumentTimeout(
                    f"{t.name}: spectrum stopped after {got} wavelength lines", expected=f"lines up to {end_nm:g} nm"
                ) from None
            lines.append(line)
            head = line.split(",")[0].strip()
            try:
                reached = reached or float(head) >= end_nm
            except ValueError:
                pass
        text = "\r\n".join(lines)
        return parse_pr_spectrum(text[text.index(header) :]), text

    def _native_grid(self) -> np.ndarray:
        start, end, step = self.grid_nm
        return np.arange(start, end + step / 2, step)

    def measure(self) -> Reading:
        t = self._require()
        with t.bounded(exchange_limit(READING_LIMIT_S, self.timeout_s), "the reading (M5, D2)"):
            return self._measure(t)

    def _measure(self, t: SerialTransport) -> Reading:
        table, warnings = self.status_table, []
        t.flush_input()
        self._command(MEASURE_SPECTRUM)
        spectrum, raw = self._read_spectrum("M5")
        if spectrum.status in table.sync_failure:
            # PR670measspd.m / PR655measspd.m: turn sync off and measure again
            warnings.append(f"sync failure (code {spectrum.status}); measured again with sync off")
            t.flush_input()
            self._command(SYNC_OFF)
            t.read_quiet(self._wait(COMMAND_TIMEOUT_S), TAIL_S, what="the answer to SS0")
            self._command(MEASURE_SPECTRUM)
            spectrum, raw = self._read_spectrum("M5 (sync off)")
        code = spectrum.status
        if code in table.too_dark:
            grid = self._native_grid()
            return Reading(
                self.model,
                grid,
                np.zeros_like(grid),
                np.zeros(3),
                status=f"too dark (PR code {code})",
                raw=raw,
                XYZ_source="spectrum",
                identity=self.identity,
                warnings=(*warnings, "too little light: radiance reported as 0"),
            )
        if code not in table.usable or spectrum.wavelength_nm.size == 0:
            raise InstrumentReportedError(
                f"{t.name}: M5 answered code {code} ({table.meaning(code)} for the {self.label})", code=str(code)
            )
        status = "ok" if code == 0 else f"{table.usable[code]} (PR code {code})"
        XYZ, source = self._last_XYZ(spectrum, warnings)
        return Reading(
            self.model,
            spectrum.wavelength_nm,
            spectrum.values,
            XYZ,
            status=status,
            raw=raw,
            XYZ_source=source,
            identity=self.identity,
            warnings=tuple(warnings),
        )

    def _last_XYZ(self, spectrum: PRSpectrum, warnings: list[str]) -> tuple[np.ndarray, str]:
        """XYZ of the last measurement (``D2``); computed from the spectrum if the meter cannot say."""
        t = self._require()
        if self._d2_silent:
            warnings.append("D2 went unanswered before; XYZ computed from the spectrum")
            return self._computed_XYZ(spectrum), "spectrum"
        t.flush_input()
        self._command(LAST_XYZ)
        try:
            wait = min(self._wait(COMMAND_TIMEOUT_S), t.remaining())
            status, units, XYZ = parse_pr_xyz(t.read_line(wait, what="the D2 reply"))
            if status in self.status_table.usable and units in PR_UNITS:
                if PR_UNITS[units] == "fL":
                    warnings.append("meter reports foot-lamberts; XYZ converted to cd/m²")
                    XYZ = XYZ * FOOT_LAMBERT
                return XYZ, "instrument"
            unit = PR_UNITS.get(units, "an unknown unit")
            warnings.append(f"D2 answered status {status}, units code {units} ({unit}); XYZ computed from the spectrum")
        except (InstrumentTimeout, InstrumentProtocolError) as exc:
            self._d2_silent = isinstance(exc, InstrumentTimeout) and not t.drain()
            warnings.append(f"no XYZ from D2 ({exc.message}); XYZ computed from the spectrum")
        t.drain()
        return self._computed_XYZ(spectrum), "spectrum"

    @staticmethod
    def _computed_XYZ(spectrum: PRSpectrum) -> np.ndarray:
        from colorstation.colorimetry import spectral_to_XYZ
        from colorstation.spectra import resample

        return spectral_to_XYZ(resample(spectrum.wavelength_nm, spectrum.values))


class PR655(PR6xx):
    """PR-655: 101 points, 380–780 nm at 4 nm (PR655parsespdstr.m); PR-650 status codes (PR655measspd.m)."""

    model, label = "pr655", "PR-655"
    grid_nm = (380.0, 780.0, 4.0)
    status_table = PR655_STATUS


class PR670(PR6xx):
    """PR-670: 201 points, 380–780 nm at 2 nm (PR670parsespdstr.m); status codes of PR670measspd.m."""

    model, label = "pr670", "PR-670"
    grid_nm = (380.0, 780.0, 2.0)
