"""The byte protocols of the simulated instruments (one state machine per family).

Each class reproduces what instruments.md §9 asks of a simulator: the PR-6xx
take commands byte by byte, ``PHOTO`` without CR, answer CR LF and send the
``M5`` header plus one line per wavelength; the CS-2000 answers ``MEAS,1``
twice and serves ``MEDR`` blocks of 100/100/100/101 values (``ER20`` before
any measurement); the specbos answers ACK/NAK, BELL after ``*init`` and
CR-separated ``*fetch:sprad`` tokens. The stand-in ``spotread`` executable
is :mod:`colorstation.instruments.sim.spotread`.
"""

from __future__ import annotations

from abc import abstractmethod

import numpy as np

from colorstation.instruments.parsers import ACK, BELL, KM_BLOCK_SIZES, NAK
from colorstation.instruments.sim.pty import PtySimulator

GARBAGE = b"\x8f#\xfe?ZZ!\x00q\r\n"


class _SimPR(PtySimulator):
    """PR-655/PR-670: remote mode, CR-terminated commands, M5/D2/SSn replies."""

    default_format = "{:.3e}"

    def __init__(
        self,
        spectrum=None,
        *,
        start_remote: bool = False,
        status: int = 0,
        error_code: int = -8,
        units: str = "0",
        **options,
    ):
        super().__init__(spectrum, **options)
        self.remote = start_remote
        self.status = status
        self.error_code = error_code
        self.units = units  # the units field as sent: "0" or the 4-digit "0000" some firmware writes
        self._buf = b""

    def feed(self, byte: bytes) -> None:
        if self.faults.kind == "mute":
            return
        self._buf += byte
        if not self.remote:
            if self._buf.endswith(b"PHOTO"):
                self.remote, self._buf = True, b""
                self.send(b" REMOTE MODE\r\n")
            elif byte in (b"\r", b"\n", b"Q"):
                self._buf = b""
            return
        if self._buf == b"Q":
            self.remote, self._buf = False, b""
        elif byte in (b"\r", b"\n"):  # CR (the manual) or LF (psychopy)
            command, self._buf = self._buf[:-1].strip(), b""
            if command:
                self.commands.append(command)
                self.handle(command.upper())

    def handle(self, command: bytes) -> None:
        if command == b"M5":
            self.measure()
        elif command == b"D2":
            X, Y, Z = self.XYZ_of_served() if self.served is not None else np.zeros(3)
            self.served_XYZ = np.array([float(f"{c:.4e}") for c in (X, Y, Z)])
            self.send(f"{self.status:05d},{self.units},{X:.4e},{Y:.4e},{Z:.4e}\r\n".encode())
        elif command.startswith(b"S"):
            self.send(b"0000\r\n")
        else:
            self.send(b"0001\r\n")

    def measure(self) -> None:
        fault = self.next_fault()
        if not self.wait(self.measure_seconds) or fault == "timeout":
            return
        if fault == "disconnect":
            self.disconnect()
            return
        if fault == "garbage":
            self.send(GARBAGE)
            return
        if fault == "error":
            self.send(f"{self.error_code:05d}\r\n".encode())
            return
        grid, values, text = self.native_spectrum()
        peak = grid[int(np.argmax(values))]
        lines = [f"{self.status:05d},{self.units},{peak:.3e},{values.sum():.3e},{0.0:.3e}"]
        lines += [f"{w:g},{t}" for w, t in zip(grid, text)]
        if fault == "short":
            lines = lines[: len(lines) // 2]
        self.send("".join(line + "\r\n" for line in lines).encode())


class SimPR655(_SimPR):
    """PR-655: 4 nm grid; its status codes follow the PR-650 (-8 sync failure, -1/10 too dark)."""

    model, grid_nm = "pr655", (380.0, 780.0, 4.0)


class SimPR670(_SimPR):
    model, grid_nm = "pr670", (380.0, 780.0, 2.0)


class _AcknowledgingSimulator(PtySimulator):
    """An instrument that acknowledges the measure command, measures for ``measure_seconds`` and
    then says it is done (CS-2000, specbos); :meth:`measure` plays the fault scheduled for it."""

    def measure(self) -> None:
        fault = self.next_fault()
        if fault == "timeout":
            return
        if fault == "garbage":
            self.send(GARBAGE)
            return
        self.acknowledge()
        if not self.wait(self.measure_seconds):
            return
        if fault == "disconnect":
            self.disconnect()
        elif fault == "error":
            self.report_error()
        else:
            self.finish(short=fault == "short")

    @abstractmethod
    def acknowledge(self) -> None:
        """Answer the measure command before measuring."""

    @abstractmethod
    def report_error(self) -> None:
        """Answer the finished measurement with the instrument's error code."""

    @abstractmethod
    def finish(self, short: bool) -> None:
        """Keep the spectrum to serve (``short``: serve it cut off) and say the measurement is done."""


class SimCS2000(_AcknowledgingSimulator):
    """CS-2000: RMTS, IDDR, MSWE, MEAS,1 (two replies), MEDR kinds 0/1/2.

    As the protocol document says, while the MEASURE key is enabled (until
    ``MSWE,0``) reading the last spectral block clears the data, and
    ``MEDR,2`` then answers ``ER20``. ``calculation_error`` plays the
    instrument's calculation error: ``"spectrum"`` or ``"xyz"`` send
    ``-9.9999E+09`` there, ``"zero"`` sends X = Y = Z = 0 as firmware 1.01 does.
    """

    model, grid_nm = "cs2000", (380.0, 780.0, 1.0)

    def __init__(
        self,
        spectrum=None,
        *,
        error_code: str = "ER10",
        integration_us: int = 500000,
        calculation_error: str | None = None,
        **options,
    ):
        super().__init__(spectrum, **options)
        self.error_code = error_code
        self.integration_us = integration_us
        self.calculation_error = calculation_error
        self.key_enabled = True
        self.remote = False
        self.short = False
        self._text: list[str] | None = None
        self._buf = b""

    def reply(self, text: str) -> None:
        self.send(text.encode() + b"\r\n")

    def feed(self, byte: bytes) -> None:
        if self.faults.kind == "mute":
            return
        if byte not in (b"\r", b"\n"):
            self._buf += byte
            return
        command, self._buf = self._buf.decode("latin-1").strip(), b""
        if command:
            self.commands.append(command.encode())
            self.handle(command)

    def handle(self, command: str) -> None:
        if command in ("RMTS,1", "RMTS,0"):
            self.remote = command.endswith("1")
            self.reply("OK00")
        elif not self.remote:
            self.reply("ER00")
        elif command == "IDDR":
            self.reply("OK00,CS-2000,1,10001234")
        elif command in ("MSWE,0", "MSWE,1"):
            self.key_enabled = command.endswith("1")
            self.reply("OK00")
        elif command == "MEAS,1":
            self.measure()
        elif command.startswith("MEDR,"):
            self.read_data(command)
        else:
            self.reply("ER00")

    def acknowledge(self) -> None:
        self.reply(f"OK00,{int(np.ceil(self.measure_seconds))}")

    def report_error(self) -> None:
        self.reply(self.error_code)

    def finish(self, short: bool) -> None:
        _, _, self._text = self.native_spectrum()
        self.short = short
        self.reply("OK00")

    def read_data(self, command: str) -> None:
        if self._text is None:
            self.reply("ER20")
            return
        parts = command.split(",") + ["", "", ""]
        kind, block = parts[1], parts[3]
        if kind == "1" and block in ("1", "2", "3", "4"):
            k = int(block) - 1
            start = sum(KM_BLOCK_SIZES[:k])
            values = self._text[start : start + KM_BLOCK_SIZES[k]]
            if self.short and k == 1:
                values = values[:60]
            if self.calculation_error == "spectrum" and k == 2:
                values = ["-9.9999E+09", *values[1:]]
            self.reply(",".join(["OK00", *values]))
            if self.key_enabled and k == 3:
                self._text = None  # the document: with the key enabled, reading the spectrum clears the data
        elif kind == "2":
            X, Y, Z = self.XYZ_of_served()
            if self.calculation_error == "zero":
                X = Y = Z = 0.0
            self.served_XYZ = np.array([float(f"{c:.4e}") for c in (X, Y, Z)])
            s = (X + Y + Z) or 1.0
            fields = [0.0, Y, X, Y, Z, X / s, Y / s] + [0.0] * 17
            text = [f"{f:.4e}" for f in fields]
            if self.calculation_error == "xyz":
                text[2:5] = ["-9.9999E+09"] * 3
            self.reply(",".join(["OK00", *text]))
        elif kind == "0":
            self.reply(f"OK00,0,2,{self.integration_us},0,0")
        else:
            self.reply("ER17")


class SimSpecbos(_AcknowledgingSimulator):
    """specbos 1211 (or 1201): ``*`` commands ending in CR; ACK/NAK for setters, BELL after ``*init``.

    Its predefined range runs to 1000 nm; ``*conf:wran`` sets the served grid.
    """

    model, grid_nm = "specbos", (380.0, 1000.0, 1.0)
    default_format = "{:.6e}"

    def __init__(self, spectrum=None, *, error_code: int = 120, identity: str = "JETI_SB1211 sim 1.0", **options):
        super().__init__(spectrum, **options)
        self.error_code = error_code
        self.identity = identity  # a 1201 answers "SB05…"
        self.last_error = 0
        self.measured = False
        self.short = False
        self._buf = b""

    def feed(self, byte: bytes) -> None:
        if self.faults.kind == "mute":
            return
        if byte == b"\n":
            return
        if byte != b"\r":
            self._buf += byte
            return
        command, self._buf = self._buf.decode("latin-1").strip(), b""
        self.commands.append(command.encode())
        self.handle(command.lower())

    def nak(self, code: int) -> None:
        self.last_error = code
        self.send(NAK)

    def handle(self, command: str) -> None:
        queries = {
            "*idn?": self.identity,
            "*contr:mhead?": "mhead: 0",
            "*para:wavbeg?": f"Predefined start wave: {self.grid_nm[0]:g}",
            "*para:wavend?": f"Predefined end wave: {self.grid_nm[1]:g}",
            "*stat:err?": f"Error Code: {self.last_error}",
        }
        if command in queries:
            self.send(queries[command].encode() + b"\r")
        elif command.startswith("*conf:wran "):
            start, end, step = (float(x) for x in command.split()[1:4])
            self.grid_nm = (start, end, step)
            self.send(ACK)
        elif command.startswith(("*conf:", "*para:", "*contr:")) and "?" not in command:
            self.send(ACK)
        elif command == "*init":
            self.measure()
        elif command == "*fetch:xyz" and self.measured:
            X, Y, Z = self.XYZ_of_served()
            self.served_XYZ = np.array([float(f"{c:.6f}") for c in (X, Y, Z)])
            self.send(f"X: {X:.6f}\rY: {Y:.6f}\rZ: {Z:.6f}\r".encode())
        elif command == "*fetch:sprad" and self.measured:
            self.send_spectrum()
        else:
            self.nak(4 if not command.startswith("*fetch") else 24)

    def acknowledge(self) -> None:
        self.send(ACK)

    def report_error(self) -> None:
        self.nak(self.error_code)

    def finish(self, short: bool) -> None:
        self.measured = True
        self.short = short
        self.send(BELL)

    def send_spectrum(self) -> None:
        _, _, text = self.native_spectrum()
        tokens = [f"{self.grid_nm[0]:g}", f"{self.grid_nm[1]:g}", *text]
        if self.short:
            tokens = tokens[: len(tokens) // 2]
        self.send("".join(t + "\r" for t in tokens).encode() + (b"" if self.short else b"\r"))
