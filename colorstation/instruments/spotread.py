"""ArgyllCMS ``spotread`` as an external program (instruments.md §4.1).

Each reading runs ``spotread -N -O -s -x -e|-p -c PORT``: no calibration
prompt, one reading then exit, print the spectrum, print XYZ with Yxy, in
emissive (``-e``) or telephoto (``-p``) absolute mode, on Argyll's port
number PORT. The output is parsed by :func:`parsers.parse_spotread`; a
missing program, a timeout, a non-zero exit or output without a result are
clear :class:`InstrumentError` messages.
"""

from __future__ import annotations

import os
import shutil
import subprocess

from colorstation.errors import InstrumentError, InstrumentProtocolError, InstrumentReportedError, InstrumentTimeout
from colorstation.instruments.base import Instrument, Reading
from colorstation.instruments.parsers import parse_spotread

MEASURE_TIMEOUT_S = 120.0
MODES = {"emissive": "-e", "telephoto": "-p"}
#: environment variable naming the spotread executable (else ``spotread`` on PATH)
EXECUTABLE_ENV = "COLORSTATION_SPOTREAD"


class Spotread(Instrument):
    """Any spectral instrument ArgyllCMS supports, through ``spotread``.

    Parameters
    ----------
    port : str
        Argyll's port number (``spotread -?`` lists them), e.g. ``"1"``.
    timeout_s : float, optional
        Longest run of one spotread (default 120 s).
    executable : str, optional
        The program (default ``$COLORSTATION_SPOTREAD`` or ``spotread`` on PATH).
    mode : str
        ``"emissive"`` (``-e``, default) or ``"telephoto"`` (``-p``).
    extra_args : sequence of str
        More spotread options (``-Y A``, ``-H``, ``-X file.ccss`` …).
    """

    model, label = "spotread", "ArgyllCMS spotread"

    def __init__(
        self,
        port: str,
        *,
        timeout_s: float | None = None,
        executable: str | None = None,
        mode: str = "emissive",
        extra_args=(),
    ):
        if not str(port).isdigit():
            raise InstrumentError(
                f"spotread port {port!r} is not a number", expected="the port number that `spotread -?` lists (1, 2, …)"
            )
        if mode not in MODES:
            raise InstrumentError(f"unknown spotread mode {mode!r}", expected=" or ".join(MODES))
        self.port = str(port)
        self.timeout_s = MEASURE_TIMEOUT_S if timeout_s is None else timeout_s
        self.executable = executable or os.environ.get(EXECUTABLE_ENV) or "spotread"
        self.mode = mode
        self.extra_args = tuple(extra_args)
        self._program: str | None = None

    def command(self) -> list[str]:
        """The argument list of one reading."""
        return [
            self._program or self.executable,
            "-N",
            "-O",
            "-s",
            "-x",
            MODES[self.mode],
            *self.extra_args,
            "-c",
            self.port,
        ]

    def connect(self) -> None:
        program = shutil.which(self.executable)
        if program is None:
            raise InstrumentError(
                f"spotread program {self.executable!r} not found",
                expected=f"ArgyllCMS installed (spotread on PATH) or ${EXECUTABLE_ENV} set",
            )
        self._program = program

    def close(self) -> None:
        self._program = None

    def measure(self) -> Reading:
        if self._program is None:
            raise InstrumentError("spotread is not connected", expected="connect() before measure()")
        try:
            done = subprocess.run(
                self.command(), input="q\n", capture_output=True, text=True, timeout=self.timeout_s, errors="replace"
            )
        except subprocess.TimeoutExpired:
            raise InstrumentTimeout(
                f"spotread gave no reading within {self.timeout_s:g} s",
                expected="the instrument connected on port " + self.port,
            ) from None
        except OSError as exc:
            raise InstrumentError(f"cannot run {self._program}: {exc}") from None
        output = done.stdout + done.stderr
        tail = " | ".join(line.strip() for line in output.strip().splitlines()[-3:])[-300:]
        if done.returncode != 0:
            raise InstrumentReportedError(
                f"spotread exited with status {done.returncode}: {tail}", code=str(done.returncode)
            )
        try:
            wavelength_nm, radiance, XYZ = parse_spotread(done.stdout)
        except InstrumentProtocolError as exc:
            raise InstrumentProtocolError(f"{exc.message}; spotread said: {tail}", expected=exc.expected) from None
        return Reading(self.model, wavelength_nm, radiance, XYZ, raw=done.stdout, identity=self._program)
