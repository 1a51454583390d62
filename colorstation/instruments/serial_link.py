"""Serial transport: port settings, paced writes and reads that always time out.

The transport knows bytes, not commands. Every read takes a timeout (the
longest wait for the first byte) and most take a *stall* timeout too (the
longest silence once a reply has started). A driver wraps each whole
exchange (connecting, one reading) in :meth:`SerialTransport.bounded`: an
overall deadline and a byte budget that every read inside it obeys, so an
instrument that babbles, sends endless empty lines or an endless spectrum,
or trickles bytes one by one gives an :class:`InstrumentError` subclass on
time, never a hang. Everything sent and received is kept in
:attr:`SerialTransport.transcript`.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

import serial

try:
    import termios

    _PORT_ERRORS: tuple[type[BaseException], ...] = (serial.SerialException, OSError, termios.error)
except ImportError:  # Windows: pyserial raises SerialException/OSError only
    _PORT_ERRORS = (serial.SerialException, OSError)

from colorstation.errors import InstrumentDisconnected, InstrumentError, InstrumentProtocolError, InstrumentTimeout

#: longest single blocking read of the port (s); reads loop on it to check deadlines
_POLL_S = 0.05
#: no reply of these protocols is longer (the largest, a CS-2000 block, is ~1.5 kB)
MAX_REPLY_BYTES = 256 * 1024
#: longest time a reply may take to arrive once its first byte is there (s)
MAX_REPLY_S = 60.0
#: no exchange of these protocols (a connection, one reading) receives more; a spectrum is < 16 kB
MAX_EXCHANGE_BYTES = 64 * 1024
#: a read whose own timeout ends this close after the overall deadline keeps its own timeout (s)
_BOUND_SLACK_S = 0.1
#: a user's timeout plus this bounds a whole exchange: room for the protocol's fixed pauses (s)
EXCHANGE_GRACE_S = 1.0


def exchange_limit(default_s: float, timeout_s: float | None) -> float:
    """Overall limit of one exchange (connecting, a reading): the model's ``default_s``, or the user's timeout."""
    return default_s if timeout_s is None else timeout_s + EXCHANGE_GRACE_S


@dataclass(frozen=True)
class PortSettings:
    """How to open the port and how to write to it.

    Attributes
    ----------
    baudrate : int
        Bits per second (ignored by USB CDC devices and pseudo-terminals).
    bytesize, parity, stopbits : int, str, float
        Character framing, e.g. 8, ``"N"``, 1 for 8N1.
    rtscts : bool
        Hardware flow control.
    char_gap_s : float
        Pause after every byte written, seconds (the PR-6xx accept one
        character at a time; 0 writes each command in one go).
    """

    baudrate: int = 9600
    bytesize: int = 8
    parity: str = "N"
    stopbits: float = 1
    rtscts: bool = False
    char_gap_s: float = 0.0


class SerialTransport:
    """A serial port with paced writes and deadline-bounded reads.

    Parameters
    ----------
    port : str
        Device path (``/dev/ttyUSB0``, ``COM3``, a pty) or pyserial URL
        (``loop://``, ``socket://host:port``).
    settings : PortSettings
    name : str
        Used in error messages (``"PR-670 on /dev/ttyACM0"``).
    """

    def __init__(self, port: str, settings: PortSettings, *, name: str = ""):
        self.port_name = port
        self.settings = settings
        self.name = name or port
        self.transcript: list[tuple[str, bytes]] = []
        self._buffer = bytearray()
        self._bound: tuple[float, float, int, str] | None = None  # (deadline, seconds, byte limit, what)
        self._received = 0
        try:
            self._port = serial.serial_for_url(
                port,
                baudrate=settings.baudrate,
                bytesize=settings.bytesize,
                parity=settings.parity,
                stopbits=settings.stopbits,
                rtscts=settings.rtscts,
                timeout=_POLL_S,
                write_timeout=5.0,
            )
        except (*_PORT_ERRORS, ValueError) as exc:
            raise InstrumentDisconnected(
                f"cannot open {port}: {exc}", expected="an existing serial port that no other program holds"
            ) from None

    # -- writing --------------------------------------------------------------------------
    def write(self, data: bytes) -> None:
        """Send ``data``; byte by byte with :attr:`PortSettings.char_gap_s` pauses if set."""
        self.transcript.append(("tx", bytes(data)))
        gap = self.settings.char_gap_s
        try:
            if gap > 0:
                for i in range(len(data)):
                    self._port.write(data[i : i + 1])
                    self._port.flush()
                    time.sleep(gap)
            else:
                self._port.write(data)
                self._port.flush()
        except _PORT_ERRORS as exc:
            raise InstrumentDisconnected(
                f"{self.name}: write failed ({exc})", expected="the instrument connected and switched on"
            ) from None

    # -- reading --------------------------------------------------------------------------
    @contextmanager
    def bounded(self, seconds: float, what: str, max_bytes: int = MAX_EXCHANGE_BYTES):
        """Every read inside the block ends by ``seconds`` from now and receives at most ``max_bytes`` in all.

        Raises :class:`InstrumentTimeout` when the deadline passes and
        :class:`InstrumentProtocolError` when more bytes arrive, naming ``what``
        (e.g. ``"the reading"``). Blocks do not nest: the inner one applies.
        """
        outer = self._bound
        self._bound, self._received = (time.monotonic() + seconds, seconds, max_bytes, what), 0
        try:
            yield
        finally:
            self._bound = outer

    def remaining(self, margin_s: float = 0.3) -> float:
        """Seconds left in the :meth:`bounded` block less ``margin_s`` (at least 0.05; inf outside a block).

        An optional query with a fallback waits at most this long, so it times out
        (and the fallback is taken) before the whole exchange does.
        """
        if self._bound is None:
            return float("inf")
        return max(self._bound[0] - time.monotonic() - margin_s, 0.05)

    def _check_bound(self) -> None:
        if self._bound is None:
            return
        deadline, seconds, max_bytes, what = self._bound
        if self._received > max_bytes:
            raise InstrumentProtocolError(
                f"{self.name}: sent more than {max_bytes} bytes during {what} (a babbling or wrong device?)",
                expected="replies of the instrument's protocol",
            )
        if time.monotonic() >= deadline:
            raise InstrumentTimeout(
                f"{self.name}: {what} did not finish within {seconds:g} s",
                expected="the instrument answering its protocol in time (or a longer --timeout)",
            )

    def _fill(self, deadline: float) -> bool:
        """Wait until bytes arrive (append them, True) or ``deadline`` passes (False).

        Raises when the :meth:`bounded` deadline passes first or its byte budget is spent.
        """
        self._check_bound()
        # the overall deadline cuts a wait that would run clearly past it; otherwise the read's own
        # timeout (and its more precise message) comes first
        cut = self._bound is not None and self._bound[0] + _BOUND_SLACK_S < deadline
        if cut:
            deadline = self._bound[0]
        while time.monotonic() < deadline:
            try:
                chunk = self._port.read(1)  # blocks at most _POLL_S
                if chunk and self._port.in_waiting:
                    chunk += self._port.read(self._port.in_waiting)
            except _PORT_ERRORS as exc:
                raise InstrumentDisconnected(
                    f"{self.name}: connection lost ({exc})", expected="the instrument connected and switched on"
                ) from None
            if chunk:
                self.transcript.append(("rx", bytes(chunk)))
                self._buffer.extend(chunk)
                self._received += len(chunk)
                self._check_bound()
                return True
        if cut:
            self._check_bound()
        return False

    def read_until(
        self,
        terminators: bytes,
        timeout_s: float,
        *,
        count: int = 1,
        stall_s: float | None = None,
        allow_partial: bool = False,
        what: str = "a reply",
    ) -> bytes:
        """Read until ``count`` bytes out of ``terminators`` have arrived.

        Parameters
        ----------
        terminators : bytes
            Each byte ends a unit (e.g. ``b"\\r\\n"``, ``b"\\x06\\x15"``).
        timeout_s : float
            Longest wait for the first byte, seconds.
        count : int
            How many terminator bytes to wait for.
        stall_s : float, optional
            Longest silence once bytes have started to arrive, seconds
            (default: only ``timeout_s`` applies).
        allow_partial : bool
            On a stall after some bytes, return them instead of raising (the
            caller's parser then says what is missing).
        what : str
            What is awaited, for the error message.

        Returns
        -------
        bytes
            Everything up to and including the last awaited terminator; later
            bytes stay buffered.
        """
        deadline = time.monotonic() + timeout_s
        hard_deadline = float("inf")
        found, scanned = 0, 0
        while True:
            while scanned < len(self._buffer):
                if self._buffer[scanned] in terminators:
                    found += 1
                    if found == count:
                        out = bytes(self._buffer[: scanned + 1])
                        del self._buffer[: scanned + 1]
                        return out
                scanned += 1
            if len(self._buffer) > MAX_REPLY_BYTES:
                raise InstrumentProtocolError(
                    f"{self.name}: {what} exceeds {MAX_REPLY_BYTES} bytes without ending",
                    expected="a reply with its terminator",
                )
            now = time.monotonic()
            if now >= min(deadline, hard_deadline):
                got = bytes(self._buffer)
                if got and allow_partial:
                    self._buffer.clear()
                    return got
                if got:
                    raise InstrumentTimeout(
                        f"{self.name}: {what} stopped after {len(got)} bytes (last: {got[-40:]!r})",
                        expected="the complete reply",
                    )
                raise InstrumentTimeout(
                    f"{self.name}: no answer within {timeout_s:g} s while waiting for {what}",
                    expected="the instrument connected, switched on and answering",
                )
            if self._fill(min(deadline, hard_deadline)):
                now = time.monotonic()
                hard_deadline = min(hard_deadline, now + MAX_REPLY_S)
                if stall_s is not None:
                    deadline = now + stall_s

    def read_line(self, timeout_s: float, *, what: str = "a reply line", stall_s: float = 2.0) -> str:
        """One non-empty line ending in CR or LF, decoded as Latin-1, stripped."""
        while True:
            line = self.read_until(b"\r\n", timeout_s, what=what, stall_s=stall_s)
            text = line.decode("latin-1").strip()
            if text:
                return text

    def read_quiet(self, timeout_s: float, quiet_s: float, *, what: str = "a reply") -> bytes:
        """Everything that arrives until ``quiet_s`` of silence (the first byte within ``timeout_s``)."""
        deadline = time.monotonic() + timeout_s
        while not self._buffer:
            if time.monotonic() >= deadline:
                raise InstrumentTimeout(
                    f"{self.name}: no answer within {timeout_s:g} s while waiting for {what}",
                    expected="the instrument connected, switched on and answering",
                )
            self._fill(deadline)
        while self._fill(time.monotonic() + quiet_s):
            pass
        out = bytes(self._buffer)
        self._buffer.clear()
        return out

    def drain(self, quiet_s: float = 0.05) -> bytes:
        """Read and drop what is still arriving, until ``quiet_s`` of silence."""
        while self._fill(time.monotonic() + quiet_s):
            pass
        out = bytes(self._buffer)
        self._buffer.clear()
        return out

    def flush_input(self) -> None:
        """Forget stale input (buffered and in the OS queue)."""
        self._buffer.clear()
        try:
            self._port.reset_input_buffer()
        except _PORT_ERRORS as exc:
            raise InstrumentDisconnected(f"{self.name}: connection lost ({exc})") from None

    def set_baudrate(self, baudrate: int) -> None:
        """Change the bit rate of the open port."""
        try:
            self._port.baudrate = baudrate
        except (*_PORT_ERRORS, ValueError) as exc:
            raise InstrumentError(f"{self.name}: cannot set {baudrate} baud ({exc})") from None

    def close(self) -> None:
        """Close the port (idempotent, never raises)."""
        try:
            self._port.close()
        except _PORT_ERRORS:
            pass
